"""What every peer mesher needs to know about a case, read once from an :class:`anisomesh.Domain`.

The peers cannot use our exact curves, so each adapter gets a :class:`Problem`: the curve
pieces of the domain (curve, parameter interval, end vertices), the closed loops that bound
each region (signed piece lists, chained end to end), one point inside each hole, and helpers
to sample a piece at a spacing taken from the metric.  Metric helpers work on ``(N, 2, 2)``
tensor arrays: sizes are ``1/sqrt(eigenvalue)`` (unit length in the metric is the target).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, List, Sequence, Tuple

import numpy as np
import shapely.geometry as sg
from shapely.ops import unary_union

Metric = Callable[[np.ndarray], np.ndarray]


def eig_range(M: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Smallest and largest eigenvalue of each symmetric 2x2 tensor in ``M`` (N, 2, 2)."""
    a, b, c = M[:, 0, 0], 0.5 * (M[:, 0, 1] + M[:, 1, 0]), M[:, 1, 1]
    mean = 0.5 * (a + c)
    rad = np.sqrt((0.5 * (a - c)) ** 2 + b * b)
    return mean - rad, mean + rad


def smallest_size(metric: Metric, xy: np.ndarray) -> np.ndarray:
    """Smallest metric size ``1/sqrt(lambda_max)`` at each point: the isotropic peers' size."""
    return 1.0 / np.sqrt(eig_range(metric(np.asarray(xy, dtype=float)))[1])


@dataclass
class Piece:
    """A piece of an input curve: ``curve.point(t)`` for ``t`` in ``[ta, tb]``."""

    curve: object
    curve_id: int
    ta: float
    tb: float
    va: int
    vb: int

    def points(self, t: np.ndarray) -> np.ndarray:
        return np.asarray(self.curve.point(np.asarray(t, dtype=float)), dtype=float).reshape(-1, 2)


@dataclass
class Problem:
    """The domain as the peers see it (see the module docstring)."""

    pieces: List[Piece]
    vertices: np.ndarray                 # (V, 2) piece end points
    loops: List[List[List[int]]]         # per region: [outer loop, hole loops...], signed 1-based piece ids
    free_pieces: List[Tuple[int, int]]   # (piece, region) for pieces on no loop (embedded curves)
    holes: np.ndarray                    # (H, 2) one point inside each uncovered part of the bbox
    bbox: Tuple[float, float, float, float]
    size: float
    region_polygons: list

    @classmethod
    def from_domain(cls, domain) -> "Problem":
        curves = list(domain.curves)
        pv = np.asarray(domain.piece_vertices, dtype=np.int64)
        pt = np.asarray(domain.piece_t, dtype=float)
        pieces = [Piece(curves[int(c)], int(c), float(t[0]), float(t[1]), int(v[0]), int(v[1]))
                  for c, t, v in zip(domain.piece_curve, pt, pv)]
        size = float(domain.size)
        polys = list(domain.regions)
        loops, on_loop = _region_loops(pieces, polys, size)
        free = []
        for k, p in enumerate(pieces):
            if k in on_loop:
                continue
            mid = sg.Point(*p.points(np.array([0.5 * (p.ta + p.tb)]))[0])
            owners = [r for r, poly in enumerate(polys) if poly.buffer(1e-9 * size).contains(mid)]
            free.append((k, owners[0] if owners else -1))
        x0, y0, x1, y1 = (float(v) for v in domain.bbox)
        pad = 0.05 * size
        box = sg.box(x0 - pad, y0 - pad, x1 + pad, y1 + pad)
        rest = box.difference(unary_union(polys))
        parts = list(getattr(rest, "geoms", [rest])) if not rest.is_empty else []
        holes = np.array([list(g.representative_point().coords)[0] for g in parts if g.area > 0],
                         dtype=float).reshape(-1, 2)
        return cls(pieces, np.asarray(domain.vertices, dtype=float), loops, free, holes,
                   (x0, y0, x1, y1), size, polys)

    def discretize(self, k: int, spacing: Callable[[np.ndarray], np.ndarray],
                   tangent_metric: Metric | None = None) -> np.ndarray:
        """Parameters splitting piece ``k`` into pieces of about unit length.

        Length is ``|c'| / spacing(c)`` (an isotropic size field), or, with ``tangent_metric``,
        ``sqrt(c'^T M c')`` (the metric length along the curve).  Returns sorted parameters
        including both ends; at least one interval.
        """
        p = self.pieces[k]
        n = 2048
        for _ in range(4):
            t = np.linspace(p.ta, p.tb, n + 1)
            xy = p.points(t)
            d = np.asarray(p.curve.derivative(t), dtype=float).reshape(-1, 2)
            if tangent_metric is None:
                dens = np.hypot(d[:, 0], d[:, 1]) / spacing(xy)
            else:
                M = tangent_metric(xy)
                dens = np.sqrt(np.einsum("ni,nij,nj->n", d, M, d))
            cum = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(t))])
            total = cum[-1]
            if total * 8 <= n:
                break
            n = int(8 * total) + 1
        m = max(1, int(round(total)))
        out = np.interp(np.linspace(0.0, total, m + 1), cum, t)
        out[0], out[-1] = p.ta, p.tb
        return out

    def pslg(self, spacing: Callable[[np.ndarray], np.ndarray],
             tangent_metric: Metric | None = None) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Planar straight line graph of all pieces: ``(vertices, segments, segment piece ids)``.

        Piece end vertices are shared (``self.vertices`` come first); interior samples lie on
        the exact curves.
        """
        verts = [self.vertices]
        segs, owner = [], []
        nxt = len(self.vertices)
        for k, p in enumerate(self.pieces):
            t = self.discretize(k, spacing, tangent_metric)
            inner = p.points(t[1:-1])
            ids = np.concatenate([[p.va], nxt + np.arange(len(inner)), [p.vb]])
            nxt += len(inner)
            verts.append(inner)
            segs.append(np.stack([ids[:-1], ids[1:]], axis=1))
            owner.append(np.full(len(ids) - 1, k))
        return np.vstack(verts), np.vstack(segs).astype(np.int32), np.concatenate(owner)


def _region_loops(pieces: Sequence[Piece], polys: Sequence, size: float):
    """Signed piece loops bounding each region polygon, and the set of pieces on some loop.

    The region polygons are coarse samplings of the curves, so a piece belongs to the ring(s)
    nearest to its midpoint (within twice the nearest distance, and 5% of the domain size).
    """
    mids = [sg.Point(*p.points(np.array([0.5 * (p.ta + p.tb)]))[0]) for p in pieces]
    rings = [(r, ring) for r, poly in enumerate(polys) for ring in [poly.exterior] + list(poly.interiors)]
    D = np.array([[ring.distance(m) for _, ring in rings] for m in mids]).reshape(len(mids), len(rings))
    near = D.min(axis=1, initial=np.inf)[:, None] if len(rings) else D
    member = (D <= 2.0 * near + 1e-9 * size) & (D <= 0.05 * size)
    loops: List[List[List[int]]] = [[] for _ in polys]
    for j, (r, _) in enumerate(rings):
        loops[r].append(_chain(pieces, [int(k) for k in np.nonzero(member[:, j])[0]]))
    return loops, set(int(k) for k in np.nonzero(member.any(axis=1))[0])


def _chain(pieces: Sequence[Piece], members: List[int]) -> List[int]:
    """Order ring pieces end to end; a piece travelled backwards gets a negative id (1-based)."""
    left = list(members)
    first = left.pop(0)
    out, end, start = [first + 1], pieces[first].vb, pieces[first].va
    while left:
        for k in left:
            if pieces[k].va == end:
                out.append(k + 1)
                end = pieces[k].vb
                break
            if pieces[k].vb == end:
                out.append(-(k + 1))
                end = pieces[k].va
                break
        else:
            raise ValueError(f"pieces {left} do not continue the loop at vertex {end}")
        left.remove(k)
    if end != start:
        raise ValueError("region boundary pieces do not close a loop")
    return out
