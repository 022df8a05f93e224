"""The PRCG (piecewise regular curve graph) to mesh: validated curves, regions and pieces.

``Domain(curves, points=(), tol=None, max_turn=pi/4)`` checks the input, finds the regions and
splits the curves into *pieces* that satisfy the seed paper's extra conditions.  Every array is
numpy, in a deterministic order (input order of curves, then parameter order).

Conventions
-----------
- Curve ``i`` is ``curves[i]`` (any object with ``t0``, ``t1``, vectorised ``point`` and
  ``derivative``).  Curve end points closer than ``tol`` (default ``1e-7`` times the bounding
  box diagonal: well above the round-off of a CAD sketch solver, far below any feature one
  would mesh) are joined into one vertex, placed at the end point of the lowest curve index.
  ``curves[i]`` is then a :class:`~.base.Joined` view of the input curve whose ends were moved
  onto their vertices (by at most ``tol``), so the held curves meet exactly there; curves
  whose ends lie on their vertices up to round-off (``ROUND_OFF_GAP``) are held as given.
- Scale: coordinates within +-``MAX_COORDINATE`` (1e30) and an extent (bounding-box diagonal)
  of at least ``MIN_EXTENT`` (1e-30); every tolerance is relative to the extent, so shapes
  mesh alike at any scale in that range.  Outside it: :class:`GeometryError` (rescale).
- Isolated points closer than ``tol`` to a curve end point or to an earlier isolated point
  are merged into that vertex; ``points`` holds the remaining distinct ones.
- Vertices: joined curve end points (kind 0, in order of first appearance along the curve
  list), then piece split points (kind 1, by curve then parameter), then isolated points
  (kind 2).  Split points are exact curve points: ``curves[vertex_curve[v]].point(vertex_param[v])``.
- A piece ``k`` is ``curves[piece_curve[k]]`` on ``piece_t[k] = (t_a, t_b)``, ``t_a < t_b``;
  ``piece_vertices[k]`` are the vertices at ``t_a`` and ``t_b``.  ``piece_left_region`` /
  ``piece_right_region`` are the region ids on its left/right when travelled from ``t_a`` to
  ``t_b`` (-1: outside the domain).  An internal curve has the same region on both sides.
- Regions: faces of the arrangement inside the domain (see :mod:`.arrangement` for the odd
  nesting rule), ids ``0..R-1`` ordered by the lowest curve bordering them, left side first.
- ``area``/``region_area`` come from Green's theorem on the exact curves (quadrature, about
  1e-12 relative), not from the sampled ``regions`` polygons, which serve plots and lookups.
- ``small_angles``: ``(vertex, piece_i, piece_j, angle)`` for every angular sector at a vertex
  between consecutive pieces (counter-clockwise from ``piece_i`` to ``piece_j``), measured
  between the tangents, that lies inside the domain and is smaller than 60 degrees.
"""
from __future__ import annotations

from typing import List, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree
from shapely.geometry import Point

from ..errors import GeometryError, NoRegionError, OptionError
from . import arrangement, intersect, pieces
from . import polyline as pl
from .base import Joined
from .ops import describe, green_area, project

#: default largest tangent turning of one piece (radians): 45 degrees
MAX_TURN = np.pi / 4
#: default join tolerance relative to the bounding box diagonal
REL_TOL = 1e-7
#: an input angle below this (radians: 60 degrees, the seed paper's assumption) is a small
#: input angle: the Domain lists the Euclidean ones, the refiner protects and exempts those
#: small in the metric (voronoi/corners.py); the verifier keeps its own copy on purpose
SMALL_ANGLE = np.pi / 3
#: supported coordinates (absolute value) and smallest extent (bounding-box diagonal): metric
#: tensors hold 1/h^2 and their products up to 1/h^8 (relative distortion), which stay within
#: floating point for sizes between 1e-38 and 1e38; tolerances are relative to the extent, so
#: any scale in between meshes alike (tested from 1e-30 to 1e30)
MAX_COORDINATE = 1e30
MIN_EXTENT = 1e-30
#: end gaps up to this times the diagonal are round-off (a full circle's sin(2 pi)), far below
#: what ``verify`` resolves (1e-9): such curves are held as given, larger joined gaps moved
ROUND_OFF_GAP = 1e-12


def _name(curves: Sequence, i: int) -> str:
    return f"curve {i} ({describe(curves[i])})"


def _fmt(p) -> str:
    return f"({p[0]:.9g}, {p[1]:.9g})"


def _union_find_clusters(xy: np.ndarray, tol: float) -> np.ndarray:
    """Cluster id per point (ids by first appearance) joining points closer than ``tol``."""
    parent = np.arange(len(xy))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    if len(xy) > 1:
        for a, b in sorted(cKDTree(xy).query_pairs(tol)):
            ra, rb = find(a), find(b)
            if ra != rb:
                parent[max(ra, rb)] = min(ra, rb)
    ids: dict = {}
    return np.array([ids.setdefault(find(k), len(ids)) for k in range(len(xy))], dtype=np.int64)


class Domain:
    """Validated, preprocessed input of the mesher: curves, isolated points, regions, pieces.

    Raises :class:`~anisomesh.errors.GeometryError` (invalid or irregular curve, curve or point
    outside every region, point on a curve), :class:`~anisomesh.errors.IntersectionError`
    (crossing, overlap, T-junction, self-intersection) or
    :class:`~anisomesh.errors.NoRegionError` (nothing closed to mesh).
    """

    def __init__(self, curves: Sequence, points: ArrayLike = (), tol: Optional[float] = None,
                 max_turn: float = MAX_TURN):
        self.curves: List = list(curves)
        if not self.curves:
            raise NoRegionError("no curves given: nothing bounds a region")
        if not (np.isfinite(max_turn) and max_turn > 0):
            raise OptionError(f"max_turn must be finite and > 0 radians, got {max_turn}", "max_turn", max_turn)
        self.max_turn = float(max_turn)
        raw_points = self._check_points(points)
        polys = [self._check_curve(i) for i in range(len(self.curves))]

        allxy = np.vstack([p.xy for p in polys] + [raw_points])
        lo, hi = allxy.min(axis=0), allxy.max(axis=0)
        self.bbox: Tuple[float, float, float, float] = (float(lo[0]), float(lo[1]),
                                                         float(hi[0]), float(hi[1]))
        self.size = float(np.hypot(*(hi - lo)))
        if not self.size > 0:
            raise GeometryError("the curves have no extent (every point coincides)")
        self._check_scale(allxy)
        self.tol = REL_TOL * self.size if tol is None else float(tol)
        if not (np.isfinite(self.tol) and 0 < self.tol < self.size):
            raise OptionError(f"tol must be finite, > 0 and below the domain's extent {self.size:.3g}, "
                              f"got {tol}", "tol", tol)
        self.point_on_curve_tolerance = 1e-9 * self.size

        ends, corner_xy, corner_src = self._join_ends(polys)
        self._move_ends(ends, corner_xy)
        polys = [pl.with_ends(p, corner_xy[a], corner_xy[b]) for p, (a, b) in zip(polys, ends)]
        self.points = self._merge_points(raw_points, corner_xy, polys)
        polys = intersect.check(self.curves, polys, ends, corner_xy, self.tol, self.size)
        polys = [pl.with_ends(p, corner_xy[a], corner_xy[b]) for p, (a, b) in zip(polys, ends)]

        self.regions, curve_left, curve_right = arrangement.faces(polys, ends, len(corner_xy))
        #: per curve: the regions to its left and right (by its direction, -1 for none), and
        #: the largest chord error of its polyline, the regions' boundary (so the polygons
        #: misplace points only within that distance of the curve)
        self.curve_left_region, self.curve_right_region = curve_left, curve_right
        self.chord_error = np.array([float(p.sag.max()) if p.n else 0.0 for p in polys])
        if not self.regions:
            raise NoRegionError("the curves bound no closed region" + self._open_ends_hint(ends, corner_xy))
        for i in range(len(self.curves)):
            if curve_left[i] < 0 and curve_right[i] < 0:
                raise GeometryError(f"{_name(self.curves, i)} lies outside every region (an open chain "
                                    "or a loop in a hole or outside the domain)", curve=i)
        self._check_points_inside()

        closed = ends[:, 0] == ends[:, 1]
        splits = [pieces.initial_splits(c, bool(cl), self.max_turn) for c, cl in zip(self.curves, closed)]
        splits = pieces.refine(self.curves, splits, ends, self.points, self.tol)
        self._assemble(splits, ends, corner_xy, corner_src, curve_left, curve_right)
        self.small_angles = self._small_angles()
        self._areas(curve_left, curve_right)

    # -- validation ---------------------------------------------------------------------------

    def _check_points(self, points: ArrayLike) -> np.ndarray:
        pts = np.asarray(points, dtype=float)
        if pts.size == 0:
            return np.zeros((0, 2))
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise GeometryError(f"points must have shape (P, 2), got {pts.shape}")
        bad = np.nonzero(~np.all(np.isfinite(pts), axis=1))[0]
        if len(bad):
            raise GeometryError(f"isolated point {int(bad[0])} is NaN or inf: {pts[bad[0]].tolist()}")
        return pts

    def _check_scale(self, xy: np.ndarray) -> None:
        """Coordinates within ``MAX_COORDINATE`` and an extent of at least ``MIN_EXTENT``."""
        far = float(np.abs(xy).max())
        if far > MAX_COORDINATE:
            k = int(np.argmax(np.abs(xy).max(axis=1)))
            raise GeometryError(f"coordinate {_fmt(xy[k])} is beyond the supported +-{MAX_COORDINATE:g}: "
                                "rescale the geometry (and the metric's sizes)")
        if self.size < MIN_EXTENT:
            raise GeometryError(f"the domain's extent {self.size:.3g} is below the supported {MIN_EXTENT:g}: "
                                "rescale the geometry (and the metric's sizes)")

    def _check_curve(self, i: int) -> pl.Polyline:
        """Finite parameters, finite points, regular (|c'| > 0) on samples; the initial polyline."""
        c = self.curves[i]
        name = _name(self.curves, i)
        if not all(hasattr(c, a) for a in ("t0", "t1", "point", "derivative")):
            raise GeometryError(f"curve {i} ({type(c).__name__}) lacks t0/t1/point/derivative", curve=i)
        t0, t1 = float(c.t0), float(c.t1)
        if not (np.isfinite(t0) and np.isfinite(t1) and t0 < t1):
            raise GeometryError(f"{name}: bad parameter range [{t0}, {t1}]", curve=i)
        t = np.linspace(t0, t1, 257)
        xy = np.asarray(c.point(t), dtype=float).reshape(-1, 2)
        d = np.asarray(c.derivative(t), dtype=float).reshape(-1, 2)
        bad = np.nonzero(~(np.all(np.isfinite(xy), axis=1) & np.all(np.isfinite(d), axis=1)))[0]
        if len(bad):
            raise GeometryError(f"{name} evaluates to NaN or inf at t={t[bad[0]]:.9g}", curve=i)
        speed = np.hypot(d[:, 0], d[:, 1])
        k = int(np.argmin(speed))
        if not speed[k] > 1e-12 * speed.max():
            raise GeometryError(f"{name} is not regular: zero derivative at t={t[k]:.9g}, point "
                                f"{_fmt(xy[k])}", curve=i)
        return pl.initial(c)

    def _join_ends(self, polys: List[pl.Polyline]):
        """Join curve end points within ``tol`` into corner vertices."""
        ends_xy = np.vstack([[p.xy[0], p.xy[-1]] for p in polys])
        cluster = _union_find_clusters(ends_xy, self.tol)
        n_corner = int(cluster.max()) + 1
        first = np.array([int(np.nonzero(cluster == v)[0][0]) for v in range(n_corner)])
        corner_xy = ends_xy[first]
        # (curve, parameter) each corner lies on: the first end point in the cluster
        src = [(int(k // 2), float(self.curves[k // 2].t0 if k % 2 == 0 else self.curves[k // 2].t1))
               for k in first]
        ends = cluster.reshape(-1, 2)
        for i, p in enumerate(polys):
            length = float(np.hypot(*np.diff(p.xy, axis=0).T).sum())
            if length <= 10 * self.tol:
                raise GeometryError(f"{_name(self.curves, i)} is shorter ({length:.3g}) than 10 times "
                                    f"the join tolerance {self.tol:.3g}", curve=i)
        return ends, corner_xy, src

    def _move_ends(self, ends: np.ndarray, corner_xy: np.ndarray) -> None:
        """Replace each curve whose end points are not exactly at their joined vertices by a
        :class:`~.base.Joined` view through them, so the curves the domain holds meet there."""
        for i, (a, b) in enumerate(ends):
            c = self.curves[i]
            xy = np.asarray(c.point(np.array([float(c.t0), float(c.t1)])), dtype=float).reshape(2, 2)
            gap = np.hypot(*(xy - corner_xy[[a, b]]).T).max()
            if gap > ROUND_OFF_GAP * self.size:
                self.curves[i] = Joined(c, corner_xy[a], corner_xy[b])

    def _merge_points(self, pts: np.ndarray, corner_xy: np.ndarray, polys) -> np.ndarray:
        """Drop points on corners or repeated; GeometryError for a point on a curve's interior."""
        keep: List[int] = []
        for k, p in enumerate(pts):
            if np.min(np.hypot(*(corner_xy - p).T)) <= self.tol:
                continue
            if any(np.hypot(*(pts[j] - p)) <= self.tol for j in keep):
                continue
            for i, poly in enumerate(polys):
                a, b = poly.xy[:-1], poly.xy[1:]
                dist, _ = intersect._point_segment(np.broadcast_to(p, a.shape), a, b)
                s = int(np.argmin(dist))
                if dist[s] > 2 * poly.sag.max() + self.tol:
                    continue
                c = self.curves[i]
                t = project(c, p, poly.t[max(s - 1, 0)], poly.t[min(s + 2, poly.n)])
                if np.hypot(*(np.asarray(c.point(t)) - p)) <= self.tol:
                    raise GeometryError(f"isolated point {k} {_fmt(p)} lies on {_name(self.curves, i)} "
                                        f"(t={t:.9g}); make it a curve end point instead", curve=i)
            keep.append(k)
        return pts[keep].copy() if keep else np.zeros((0, 2))

    def _check_points_inside(self) -> None:
        for p in self.points:
            q = Point(float(p[0]), float(p[1]))
            if not any(r.covers(q) for r in self.regions):
                raise GeometryError(f"isolated point {_fmt(p)} lies outside every region")

    def _open_ends_hint(self, ends: np.ndarray, corner_xy: np.ndarray) -> str:
        degree = np.bincount(ends.ravel(), minlength=len(corner_xy))
        open_ids = np.nonzero(degree == 1)[0]
        if not len(open_ids):
            return ""
        msg = f"; open end(s) at {', '.join(_fmt(corner_xy[v]) for v in open_ids[:4])}"
        if len(open_ids) > 1:
            xy = corner_xy[open_ids]
            d, _ = cKDTree(xy).query(xy, k=2)
            msg += (f"; the closest two open ends are {d[:, 1].min():.3g} apart "
                    f"(join tolerance {self.tol:.3g})")
        return msg

    # -- assembly -----------------------------------------------------------------------------

    def _assemble(self, splits, ends, corner_xy, corner_src, curve_left, curve_right) -> None:
        n_corner = len(corner_xy)
        vx = [corner_xy]
        kind = [np.zeros(n_corner, dtype=np.int64)]
        vcurve = [np.array([c for c, _ in corner_src], dtype=np.int64)]
        vparam = [np.array([t for _, t in corner_src], dtype=float)]
        pc, pt, pv = [], [], []
        nxt = n_corner
        for i, s in enumerate(splits):
            inner = s[1:-1]
            ids = np.concatenate([[ends[i, 0]], nxt + np.arange(len(inner)), [ends[i, 1]]])
            nxt += len(inner)
            if len(inner):
                vx.append(np.asarray(self.curves[i].point(inner), dtype=float).reshape(-1, 2))
                kind.append(np.ones(len(inner), dtype=np.int64))
                vcurve.append(np.full(len(inner), i, dtype=np.int64))
                vparam.append(inner)
            pc.append(np.full(len(s) - 1, i, dtype=np.int64))
            pt.append(np.column_stack([s[:-1], s[1:]]))
            pv.append(np.column_stack([ids[:-1], ids[1:]]))
        npts = len(self.points)
        vx.append(self.points.reshape(-1, 2))
        kind.append(np.full(npts, 2, dtype=np.int64))
        vcurve.append(np.full(npts, -1, dtype=np.int64))
        vparam.append(np.full(npts, np.nan))
        self.vertices = np.vstack(vx)
        self.vertex_kind = np.concatenate(kind)
        self.vertex_curve = np.concatenate(vcurve)
        self.vertex_param = np.concatenate(vparam)
        self.piece_curve = np.concatenate(pc)
        self.piece_t = np.vstack(pt).astype(float)
        self.piece_vertices = np.vstack(pv).astype(np.int64)
        self.piece_left_region = curve_left[self.piece_curve]
        self.piece_right_region = curve_right[self.piece_curve]

    def _small_angles(self) -> List[Tuple[int, int, int, float]]:
        """Sectors inside the domain narrower than 60 degrees between consecutive pieces."""
        rays = []  # (vertex, angle, piece, region CCW of the ray)
        for k, (c, (ta, tb)) in enumerate(zip(self.piece_curve, self.piece_t)):
            d = np.asarray(self.curves[c].derivative(np.array([ta, tb])), dtype=float).reshape(2, 2)
            va, vb = self.piece_vertices[k]
            rays.append((int(va), float(np.arctan2(d[0, 1], d[0, 0])), k, int(self.piece_left_region[k])))
            rays.append((int(vb), float(np.arctan2(-d[1, 1], -d[1, 0])), k, int(self.piece_right_region[k])))
        rays.sort(key=lambda r: (r[0], r[1], r[2]))
        out = []
        start = 0
        while start < len(rays):
            stop = start
            while stop < len(rays) and rays[stop][0] == rays[start][0]:
                stop += 1
            fan = rays[start:stop]
            if len(fan) >= 2:
                for a in range(len(fan)):
                    v, th_a, pa, region = fan[a]
                    _, th_b, pb, _ = fan[(a + 1) % len(fan)]
                    ang = float(np.mod(th_b - th_a, 2 * np.pi))
                    if region >= 0 and ang < SMALL_ANGLE:
                        out.append((v, pa, pb, ang))
            start = stop
        return out

    def _areas(self, curve_left: np.ndarray, curve_right: np.ndarray) -> None:
        """Region areas by Green's theorem: each curve adds its integral to the region on its
        left and subtracts it from the region on its right (internal curves cancel)."""
        origin = 0.5 * (np.array(self.bbox[:2]) + np.array(self.bbox[2:]))
        g = np.array([green_area(c, c.t0, c.t1, origin) for c in self.curves])
        area = np.zeros(len(self.regions))
        np.add.at(area, curve_left[curve_left >= 0], g[curve_left >= 0])
        np.subtract.at(area, curve_right[curve_right >= 0], g[curve_right >= 0])
        self.region_area = area
        self.area = float(area.sum())

    def __repr__(self) -> str:
        return (f"Domain({len(self.curves)} curves, {len(self.points)} points, {len(self.vertices)} vertices, "
                f"{len(self.piece_curve)} pieces, {len(self.regions)} regions, area={self.area:.6g}, "
                f"{len(self.small_angles)} small angles)")
