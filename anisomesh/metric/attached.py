"""Curve-attached metric parts evaluated exactly, off the gradation grid (issue 12).

A boundary layer is thinnest at its curve, and the gradation grid (:mod:`.gradation`, capped
at 1 M nodes) cannot carry it there where the curve is oblique to the axes: its nodes are
finer than the input, but the log-linear interpolation between them is not; at campaign
seed 297's wall (``h_normal`` 1.9e-5, 2,069:1) the graded ``h_normal`` was 3.2-3.4x the
input's (median), rippling along the wall with the grid's period, and the refiner, which
measures angles in every vertex metric, chased the ripple and never finished (docs/design.md
§7.1 item 8).  The parts attached to curves need no grid: a layer grows explicitly at a given
rate (:class:`~.boundary.BoundaryLayer`), and with its growth across capped at the gradation
rate ``1 + ln(beta)`` it is graded across by construction; the curve-conformity bound
(:class:`~.conformity.CurveBound`) grows at that rate too.  So where the grid does not carry
a layer at its curves (:func:`attach_exact`), the field is the grid intersected with these
parts evaluated exactly (:meth:`BoundaryLayer.exact`, which also bounds the tangential size
where the layer fans about an open end), :class:`AttachedGraded`: at the wall the exact
layer rules, away from it the grid still grades what the exact parts do not (where two
layer curves meet, the direction of the exact layer jumps across their bisector; grading
only the other parts on the grid made 1.2-2.9x the expected count on seeds 9, 25, 41, 73,
which the grid alone meshes at 1.0x).

Its expected count (:meth:`AttachedGraded.expected_triangles`) is the grid's (its own
quadrature) plus what the attached parts add, ``sqrt(det M) - sqrt(det M_grid)``, which is
zero beyond the band where an attached part is finer than the grid's largest size somewhere.
That correction is integrated in coordinates that follow the curves: on each side of each
attached curve at ``(s, d)`` (arc length, and distance along the normal), and in polar
coordinates about each curve end, with cells graded geometrically from a fraction of the
finest size at the curve (the layer's density ``1 / (h_t h_n(d))`` spans its scales
logarithmically).  A quadrature point counts when its curve point is its nearest point on
the attached curves (the distance the projector finds is its own: the ribbons and end fans
then partition the band) and it lies in a region.
The rows-and-cells quadrature of :mod:`.count` on axis lines needed fine lines along both
axes across an oblique layer's box: 40 s on seed 297 and 284 s on seed 361.
"""
from __future__ import annotations

import math
from typing import List, Optional, Sequence, Tuple

import numpy as np

from ..geometry.arrangement import contains_points
from .boundary import BoundaryLayer
from .conformity import CurveBound
from .count import UNIT_TRIANGLE_AREA, _polygons_of, expected_count
from .fields import Intersection, Metric, clamp_tensors
from .nearest import CurveProjector, second_derivative
from .tensors import intersect_abc, split

#: first cell of the graded quadrature cells, relative to the finest attached size
FIRST_CELL = 0.25
#: growth of the cells away from the curves and ends at the first level (its root at the next)
CELL_GROWTH = 1.25
#: cells along each curve, across the band and about each end at the first level, at most
#: (the graded cells are added); levels double them until two agree within ``rtol``
START_CELLS = 32
#: most quadrature levels (level k divides every cell into ``2**k``)
MAX_LEVELS = 5


def _leaves(metric) -> list:
    """The parts of nested plain :class:`Intersection` s (anything else is one part)."""
    if type(metric) is Intersection:
        return [q for p in metric.metrics for q in _leaves(p)]
    return [metric]


class AttachedGraded(Intersection):
    """The attached parts (exact) intersected with the graded field ``rest``, sizes clamped to
    ``[h_min, h_max]`` when given; see the module docstring.  ``attached`` are the exact
    parts, ``curves`` their curves."""

    def __init__(self, attached: Sequence[Metric], rest: Metric, h_min: Optional[float] = None,
                 h_max: Optional[float] = None):
        super().__init__(list(attached) + [rest])
        self.attached, self.rest = list(attached), rest
        self.clamp = (h_min, h_max)
        curves: dict = {}
        for p in _leaves_of(self.attached):
            for c in p.curves:
                curves.setdefault(id(c), c)
        self.curves = list(curves.values())

    def _eval(self, pts: np.ndarray) -> np.ndarray:
        M = super()._eval(pts)
        return M if self.clamp == (None, None) else clamp_tensors(M, *self.clamp)

    def describe(self) -> str:
        return "exact(" + ", ".join(p.describe() for p in self.attached) + f") on {self.rest.describe()}"

    def band(self, extent: float) -> float:
        """Distance from the attached curves beyond which every attached part is coarser
        than the rest's largest size (so adds nothing there); ``extent`` (the domain's size)
        when that is unknown."""
        top = self.rest.h_max
        if top is None:
            return extent
        if self.clamp[1] is not None:
            top = min(top, self.clamp[1])
        reach = 0.0
        for p in _leaves_of(self.attached):
            if isinstance(p, BoundaryLayer):
                edge = float(p.normal_size(np.array(p.thickness)))
                inside = (top - p.h_normal) / (p.growth - 1.0) if p.growth > 1.0 else np.inf
                reach = max(reach, inside if top <= edge else
                            p.thickness + (top / edge - 1.0) * edge / math.log(p.gradation))
            else:   # a CurveBound: h (1 + rate d / reach)
                reach = max(reach, (top / p.h_min - 1.0) * float(np.exp(max(r.max() for r in p.log_reach))) / p.rate)
        return min(max(reach, 0.0), extent)

    def expected_triangles(self, domain_or_polygons, n: int = 16, rtol: float = 0.02) -> float:
        """Unit triangles over the regions: the rest's count plus the attached parts' addition
        (module docstring), levels of the curve quadrature doubled until two agree within
        ``rtol`` (or ``MAX_LEVELS``)."""
        polys = _polygons_of(domain_or_polygons)
        rest = float(expected_count(self.rest, polys, n=n, rtol=rtol))
        quad = _CurveQuadrature(self, polys)
        prev = None
        for level in range(MAX_LEVELS):
            cur = rest + quad.correction(level) / UNIT_TRIANGLE_AREA
            if prev is not None and abs(cur - prev) <= rtol * max(abs(cur), 1e-300):
                return cur
            prev = cur
        return prev


def _leaves_of(parts: Sequence) -> List:
    """The attached parts' leaves (an exact layer with a given thickness is an intersection)."""
    return [q for p in parts for q in (p.metrics if isinstance(p, Intersection) else [p])]


def _graded_edges(length: float, fine: float, coarse: float, growth: float, both: bool) -> np.ndarray:
    """Cell edges on ``[0, length]``: steps from ``fine`` growing by ``growth`` up to
    ``coarse`` away from 0 (and from ``length`` too when ``both``), ``coarse`` between."""
    fine = min(fine, coarse)
    steps = fine * growth ** np.arange(int(math.log(coarse / fine) / math.log(growth)) + 1 if coarse > fine else 1)
    ramp = np.concatenate([[0.0], np.cumsum(steps)])
    half = 0.5 * length if both else length
    ramp = ramp[ramp < half]
    n_mid = max(1, int(math.ceil((half - ramp[-1]) / coarse)))
    side = np.concatenate([ramp, np.linspace(ramp[-1], half, n_mid + 1)[1:]])
    if not both:
        return side
    return np.concatenate([side, length - side[-2::-1]])


class _CurveQuadrature:
    """The correction integral of :class:`AttachedGraded` over ``polys`` (see the module
    docstring), at any level."""

    def __init__(self, field: AttachedGraded, polys: Sequence):
        from shapely.geometry import MultiPolygon, Point
        from shapely.ops import unary_union
        self.field, self.curves = field, field.curves
        self.region = unary_union([p for p in polys])
        if not isinstance(self.region, MultiPolygon) and not hasattr(self.region, "exterior"):
            self.region = MultiPolygon([p for p in polys])
        x0, y0, x1, y1 = self.region.bounds
        self.extent = float(np.hypot(x1 - x0, y1 - y0))
        self.band = field.band(self.extent)
        self.fine = FIRST_CELL * min(p.h_min for p in _leaves_of(field.attached))
        self.projector = CurveProjector(self.curves, spacing=max(self.fine, 1e-9 * self.extent) / FIRST_CELL)
        # the regions' polygons deviate from the exact curves: points nearer a curve than
        # that are tested for inside at this distance along the same normal
        boundary = self.region.boundary
        self.shift = []
        for c in self.curves:
            xy = np.asarray(c.point(np.linspace(float(c.t0), float(c.t1), 257)), float).reshape(-1, 2)
            dev = max(boundary.distance(Point(*p)) for p in xy)
            self.shift.append(4.0 * dev if dev < 0.01 * self.band else 0.0)
        self.ends = self._ends()

    def _ends(self) -> List[Tuple[np.ndarray, float]]:
        """The curves' end points, each once, with the inside-test shift of a curve ending there."""
        out: List[Tuple[np.ndarray, float]] = []
        for c, shift in zip(self.curves, self.shift):
            for t in (float(c.t0), float(c.t1)):
                e = np.asarray(c.point(np.array([t])), float).reshape(2)
                if not any(np.hypot(*(e - q)) <= 1e-9 * self.extent for q, _ in out):
                    out.append((e, shift))
        return out

    def correction(self, level: int) -> float:
        """``∫ sqrt(det M) - sqrt(det M_rest)`` over the band, at quadrature ``level``."""
        growth = CELL_GROWTH ** (0.5 ** level)
        cells = START_CELLS * 2 ** level
        d_edges = _graded_edges(self.band, self.fine, self.band / cells, growth, False)
        d_mid, d_w = 0.5 * (d_edges[1:] + d_edges[:-1]), np.diff(d_edges)
        total = 0.0
        for c, shift in zip(self.curves, self.shift):
            total += self._ribbon(c, shift, d_mid, d_w, cells, growth)
        phi_edges = np.linspace(-np.pi, np.pi, 4 * cells + 1)
        phi, phi_w = 0.5 * (phi_edges[1:] + phi_edges[:-1]), np.diff(phi_edges)
        u = np.column_stack([np.cos(phi), np.sin(phi)])
        for e, shift in self.ends:
            r = np.repeat(d_mid, len(phi))
            du = np.tile(u, (len(d_mid), 1))
            w = r * np.repeat(d_w, len(phi)) * np.tile(phi_w, len(d_mid))
            total += self._sum(e + r[:, None] * du, e + np.maximum(r, shift)[:, None] * du, r, w)
        return total

    def _ribbon(self, c, shift: float, d_mid: np.ndarray, d_w: np.ndarray, cells: int, growth: float) -> float:
        """Both sides of curve ``c``: cells in arc length (graded from both ends) times ``d``."""
        t_tab = np.linspace(float(c.t0), float(c.t1), 4097)
        xy = np.asarray(c.point(t_tab), float).reshape(-1, 2)
        s_tab = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
        length = float(s_tab[-1])
        s_edges = _graded_edges(length, self.fine, length / cells, growth, True)
        s_mid, s_w = 0.5 * (s_edges[1:] + s_edges[:-1]), np.diff(s_edges)
        t = np.interp(s_mid, s_tab, t_tab)
        z = np.asarray(c.point(t), float).reshape(-1, 2)
        d1 = np.asarray(c.derivative(t), float).reshape(-1, 2)
        d2 = second_derivative(c, t)
        speed = np.maximum(np.hypot(*d1.T), 1e-300)
        tangent = d1 / speed[:, None]
        normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
        kappa = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed ** 3   # signed, towards the normal
        total = 0.0
        for side in (1.0, -1.0):
            d = np.tile(d_mid, len(t))
            k = np.repeat(np.arange(len(t)), len(d_mid))
            jac = 1.0 - side * kappa[k] * d
            keep = jac > 0.0
            k, d = k[keep], d[keep]
            w = np.tile(d_w, len(t))[keep] * s_w[k] * jac[keep]
            off = side * normal[k]
            total += self._sum(z[k] + d[:, None] * off, z[k] + np.maximum(d, shift)[:, None] * off, d, w)
        return total

    def _sum(self, pts: np.ndarray, test: np.ndarray, dist: np.ndarray, w: np.ndarray) -> float:
        """Sum of ``w (sqrt det M - sqrt det M_rest)`` at the points ``pts`` (distance
        ``dist`` from their curve point) whose nearest attached-curve point is theirs and whose
        ``test`` point lies in a region; in chunks."""
        total = 0.0
        for a in range(0, len(pts), CHUNK):
            p, q, r, ww = pts[a:a + CHUNK], test[a:a + CHUNK], dist[a:a + CHUNK], w[a:a + CHUNK]
            near = self.projector.project(p)[0]
            ok = near >= r * (1.0 - 1e-6) - 1e-12 * self.extent
            ok[ok] = contains_points(self.region, q[ok])
            if not ok.any():
                continue
            p, ww = p[ok], ww[ok]
            dens = _sqrt_det(self.field(p)) - _sqrt_det(self.field.rest(p))
            total += float((np.maximum(dens, 0.0) * ww).sum())
        return total


#: quadrature points per chunk (the field's temporaries stay small)
CHUNK = 100_000


def _sqrt_det(M: np.ndarray) -> np.ndarray:
    a, b, c = split(M)
    return np.sqrt(np.clip(a * c - b * b, 0.0, None))


#: the exact parts are attached where the grid, at the median point of some layer curve, is
#: coarser than the layer by more than this factor in squared length (the gain of
#: intersecting it with the layer there; campaign seeds 9, 41, 57, 153, which the grid
#: carries: 1.08-1.39; seeds 281, 297, whose oblique walls it cannot carry: 7.1, 11)
CARRY_GAIN = 2.0
#: points per layer curve at which that is measured
CARRY_SAMPLES = 2001


def attach_exact(metric, graded: Metric, beta: float, h_min: Optional[float] = None,
                 h_max: Optional[float] = None) -> Optional[Metric]:
    """``graded`` (``metric`` graded with factor ``beta`` on the grid, after clamping to
    ``[h_min, h_max]``) intersected with ``metric``'s boundary layers and curve-conformity
    bounds evaluated exactly (layers by :meth:`BoundaryLayer.exact`), an
    :class:`AttachedGraded`, where the grid does not carry a layer at its curves (see
    ``CARRY_GAIN``); None elsewhere, and when ``metric`` has no layer."""
    parts = _leaves(metric)
    layers = [p for p in parts if isinstance(p, BoundaryLayer)]
    if not layers:
        return None
    attached = [p.exact(beta) if isinstance(p, BoundaryLayer) else p
                for p in parts if isinstance(p, (BoundaryLayer, CurveBound))]
    field = AttachedGraded(attached, graded, h_min, h_max)
    worst = 0.0
    for layer in layers:
        for c in layer.curves:
            z = np.asarray(c.point(np.linspace(float(c.t0), float(c.t1), CARRY_SAMPLES)), float).reshape(-1, 2)
            _, gain = intersect_abc(*split(graded(z)), *split(field(z)), return_gain=True)
            worst = max(worst, float(np.median(gain)))
    return field if worst > CARRY_GAIN else None
