"""Boundary-layer metric: thin cells along curves, growing geometrically away from them, and
nothing imposed beyond the layer but the gradation bound's growth.

Inside the layer, at distance ``d`` from the nearest curve, the size across the curve is
``h_n(d) = h_normal + (growth - 1) * d`` capped at ``h_tangent``: this is the thickness of
the k-th layer of a geometric stack whose layers grow by ``growth`` (layer k starts at
``d_k = h_normal (growth^k - 1)/(growth - 1)`` and has thickness ``h_normal growth^k =
h_normal + (growth - 1) d_k``).  The size along the curve is ``h_tangent``.  The direction
across is that from the nearest curve point to the query (smooth around convex corners), or
the curve normal on the curve itself.

The layer ends at its thickness ``T``: by default where the normal size has grown to
``h_tangent``, ``T = (h_tangent - h_normal) / (growth - 1)``, or the caller's ``thickness``.
Beyond it the layer must stop constraining, so that ``intersect(base, boundary_layer(...))``
is the base metric away from the layer (a layer whose far field stayed at ``h_tangent`` made a
400 x 200 plate with a hole meshed entirely at the layer's tangential size: 81,000 triangles
where 4,000 do).  It does so with an explicit growth at the gradation bound's rate: at
``d = T + s`` the layer's edge tensor ``M(T)`` is grown as Borouchaki-Hecht-Frey gradation
(:mod:`anisomesh.metric.gradation`) grows it over ``s`` along the normal, every size times
``1 + ln(gradation) * s / h_n(T)`` (isotropic ``h_tangent + ln(gradation) * s`` for the default
thickness).  So the layer alone is a finite, graded metric, and intersected with a base it
hands over to the base where the grown size passes the base's, as the engine's own gradation
(same ``gradation`` by default, :data:`anisomesh.defaults.DEFAULT_GRADATION`) would have
graded the step from the layer to the base.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from ..defaults import DEFAULT_GRADATION
from ..errors import MetricError
from .fields import Clamped, Intersection, Metric
from .nearest import CurveProjector
from .tensors import sizes_to_tensor


def _positive(value: float, name: str) -> float:
    """``value`` as a float, or :class:`MetricError` when it is not finite and > 0."""
    value = float(value)
    if not (np.isfinite(value) and value > 0):
        raise MetricError(f"boundary_layer: {name} must be finite and > 0, got {value}")
    return value


class BoundaryLayer(Metric):
    """See :func:`boundary_layer`."""

    def __init__(self, curves: Sequence, h_normal: float, h_tangent: float, growth: float,
                 thickness: Optional[float] = None, gradation: float = DEFAULT_GRADATION,
                 fan: bool = False):
        self.given_thickness = thickness
        h_normal, h_tangent = _positive(h_normal, "h_normal"), _positive(h_tangent, "h_tangent")
        growth, gradation = float(growth), float(gradation)
        if not (np.isfinite(growth) and growth >= 1.0):
            raise MetricError(f"boundary_layer: growth must be >= 1, got {growth}")
        if not (np.isfinite(gradation) and gradation > 1.0):
            raise MetricError(f"boundary_layer: gradation must be a finite factor > 1 (the growth "
                              f"beyond the layer), got {gradation}")
        if not len(curves):
            raise MetricError("boundary_layer: needs at least one curve")
        if thickness is None:
            if growth == 1.0 and h_normal < h_tangent:
                raise MetricError(f"boundary_layer: with growth 1 the normal size {h_normal:g} never "
                                  f"grows to h_tangent {h_tangent:g}: give the layer's thickness")
            thickness = 0.0 if h_normal >= h_tangent else (h_tangent - h_normal) / (growth - 1.0)
        elif not (np.isfinite(float(thickness)) and float(thickness) >= 0):
            raise MetricError(f"boundary_layer: thickness must be finite and >= 0, got {thickness}")
        self.curves = list(curves)
        self.h_normal, self.h_tangent, self.growth = h_normal, h_tangent, growth
        self.thickness, self.gradation = float(thickness), gradation
        self.h_min, self.h_max = min(h_normal, h_tangent), None   # unbounded beyond the layer
        self._projector = CurveProjector(self.curves, spacing=min(h_tangent, 10.0 * h_normal))
        self.fan = bool(fan)
        self._fan_ends = _fan_ends(self.curves) if self.fan else None

    def normal_size(self, d: np.ndarray) -> np.ndarray:
        """``h_n(d)``: size across the curves at distance ``d`` inside the layer (capped at
        ``h_tangent``)."""
        return np.minimum(self.h_normal + (self.growth - 1.0) * d, self.h_tangent)

    def growth_factor(self, d: np.ndarray) -> np.ndarray:
        """Factor (>= 1) every size of the layer's edge tensor is grown by at distance ``d``:
        ``1 + ln(gradation) (d - T) / h_n(T)`` beyond the thickness ``T``, 1 inside."""
        edge = float(self.normal_size(np.array(self.thickness)))
        return 1.0 + math.log(self.gradation) * np.maximum(d - self.thickness, 0.0) / edge

    def _eval(self, pts: np.ndarray) -> np.ndarray:
        d, foot, tan, cid = self._projector.project(pts)
        off = pts - foot
        scale = max(self.h_normal, 1e-300)
        on_curve = d <= 1e-6 * scale
        # tangent direction: perpendicular to (query - foot), or the curve tangent on the curve
        tx = np.where(on_curve, tan[:, 0], -off[:, 1])
        ty = np.where(on_curve, tan[:, 1], off[:, 0])
        angle = np.arctan2(ty, tx)
        grow = self.growth_factor(d)
        hn = self.normal_size(np.minimum(d, self.thickness))
        ht = np.full(len(pts), self.h_tangent)
        if self.fan:
            ht = np.minimum(ht, self._fan_bound(d, hn, foot, cid))
        return sizes_to_tensor(ht * grow, hn * grow, angle)

    def size_floor(self, pts: np.ndarray, enough: Optional[np.ndarray] = None) -> np.ndarray:
        """A lower bound of the smallest size at each point (:meth:`Metric.size_floor`): the
        normal size, grown beyond the thickness, at a lower bound of the distance to the
        curves (:meth:`CurveProjector.distance_floor`; both grow with the distance, and the
        tangential size and the fan bound are never below it).  A point whose size at a
        sample's distance (at least its own distance) is below ``enough`` keeps the coarse
        level's bound."""
        settled = None
        if enough is not None:
            def settled(ids: np.ndarray, d: np.ndarray) -> np.ndarray:
                return self._smallest_size(d) < enough[ids]     # the size grows with d
        return self._smallest_size(self._projector.distance_floor(pts, settled))

    def _smallest_size(self, d: np.ndarray) -> np.ndarray:
        """The smallest size at distance ``d`` from the curves: the normal size, grown beyond
        the thickness (non-decreasing in ``d``)."""
        return self.normal_size(np.minimum(d, self.thickness)) * self.growth_factor(d)

    def _fan_bound(self, d: np.ndarray, hn: np.ndarray, foot: np.ndarray, cid: np.ndarray) -> np.ndarray:
        """The tangential size bound near the layer's open ends (see :meth:`graded_form`):
        ``max(h_n, sqrt(8 FAN_SAGITTA d h_n)) + ln(gradation) s``, ``s`` the distance of the
        foot from the nearest open end of its curve (inf where the curve has none)."""
        s = np.full(len(d), np.inf)
        for k, ends in enumerate(self._fan_ends):
            sel = np.flatnonzero(cid == k)
            for e in ends:
                s[sel] = np.minimum(s[sel], np.hypot(*(foot[sel] - e).T))
        dd = np.minimum(d, self.thickness)
        return np.maximum(hn, np.sqrt(8.0 * FAN_SAGITTA * dd * hn)) + math.log(self.gradation) * s

    def graded_form(self, beta: float) -> Metric:
        """This layer as a field the mesh can follow, graded by construction with factor
        ``beta`` and never coarser than the layer: its growth across capped at ``1 + ln(beta)``
        (the rate the gradation bound allows), and its tangential size bounded near the open
        ends (``fan``).  Beyond an open end the nearest curve point is the end itself and the
        layer's direction fans about it: at distance ``d`` its rows are circles of radius
        ``d``, which an element ``h_t`` long follows within ``FAN_SAGITTA`` of its thickness
        only if ``h_t <= sqrt(8 FAN_SAGITTA d h_n)``; the bound grows at the gradation rate
        along the curve from the end.  Ends where the layer continues smoothly into another
        of its curves do not fan."""
        growth = min(self.growth, 1.0 + math.log(beta))
        out = BoundaryLayer(self.curves, self.h_normal, self.h_tangent, growth, thickness=self.given_thickness,
                            gradation=self.gradation, fan=True)
        if self.given_thickness is not None and growth < self.growth:
            # beyond a given thickness the capped layer's sizes grow from a thinner edge, faster
            return Intersection([out, self])
        return out

    def area_lower_bound(self, domain, h_min: Optional[float] = None) -> float:
        """A lower bound on this metric's area ``∫ sqrt(det M) dA`` over ``domain`` (sizes
        raised to ``h_min`` first, as the engine's clamp does), from the layer alone.

        The layer's density ``1 / (h_tangent h_n(d))`` falls with the distance ``d``; bands
        ``[r_k, r_k+1]`` (the normal size grows by ``BAND_GROWTH`` across each) count at their
        outer density.  A band's area is that of the one-sided strips of width ``r`` along
        each of the layer's curves, on each side that faces a region, in closed form
        ``r L - r^2 sum tan(theta_i / 2)`` on a polyline turning by ``theta_i`` at its
        vertices (exact on a circle's inner side), less a deficit measured with shapely at
        checkpoints ``CHECKPOINT`` times apart (the next one out serves each band): what lies
        within ``r`` of another curve (a strip point past another curve is within ``r`` of
        it) and what the strip loses folding onto itself.  The polylines' chord error
        ``sag`` is added to the distances and one ``sag`` width per side is taken off.  A
        quadrature on lines cannot see a 1e-7 layer it does not know of; this bound lets a
        request for far more triangles than the site budget be refused in well under a
        second, before the gradation grid."""
        if self.thickness <= 0.0 or self.h_normal >= self.h_tangent:
            return 0.0
        lo = 0.0 if h_min is None else float(h_min)
        radii = self._band_radii()
        total = 0.0
        for line, sag, sides, others in _layer_curves(domain, self.curves, BOUND_SAG * self.h_normal,
                                                      self.thickness):
            length, turn = line.length, _turning(line)

            def formula(r: float) -> float:
                return max(r * length - r * r * turn, 0.0)

            deficit = _Deficits(line, sides, others, sag, formula)
            prev = 0.0
            for k, r in enumerate(radii[1:]):
                inside = len(sides) * (formula(r) - (sag * length if k == 0 else 0.0)) - deficit.at(r)
                density = 1.0 / (max(self.h_tangent, lo) * max(float(self.normal_size(np.array(r + sag))), lo))
                total += max(inside - prev, 0.0) * density
                prev = max(inside, prev)
        return total

    def _band_radii(self) -> np.ndarray:
        """``0 = r_0 < r_1 < ... = thickness``: ``h_n(r_k+1) = BAND_GROWTH h_n(r_k)`` until
        the normal size reaches ``h_tangent`` (a given thickness may lie beyond: one band of
        constant density then ends it)."""
        if self.growth == 1.0:
            return np.array([0.0, self.thickness])
        cap = min(self.thickness, (self.h_tangent - self.h_normal) / (self.growth - 1.0))
        r, out = 0.0, [0.0]
        while r < cap:
            r = min(cap, (BAND_GROWTH * float(self.normal_size(np.array(r))) - self.h_normal) / (self.growth - 1.0))
            out.append(r)
        if self.thickness > r:
            out.append(self.thickness)
        return np.asarray(out)

    def describe(self) -> str:
        return (f"boundary_layer on {len(self.curves)} curve(s) h_normal={self.h_normal:g} "
                f"h_tangent={self.h_tangent:g} growth={self.growth:g} thickness={self.thickness:g}"
                + (" with open-end fan bound" if self.fan else ""))


#: bulge, in element thicknesses, of a tangential element on the circles about an open layer
#: end that :meth:`BoundaryLayer.graded_form` allows (as :data:`anisomesh.metric.conformity.SAGITTA`)
FAN_SAGITTA = 0.25
#: two layer curves ending at the same point continue smoothly (no fan) when their tangents
#: there differ by less than this angle (radians)
SMOOTH_JOINT = 1e-3


def _fan_ends(curves: Sequence) -> list:
    """For each curve, its open ends as points (2,): both ends of an open curve, less those
    where another of ``curves`` continues it smoothly (tangents within ``SMOOTH_JOINT``);
    none on a closed curve."""
    ends = []
    for c in curves:
        t = np.array([float(c.t0), float(c.t1)])
        xy = np.asarray(c.point(t), float).reshape(2, 2)
        d = np.asarray(c.derivative(t), float).reshape(2, 2)
        out = d / np.maximum(np.hypot(*d.T), 1e-300)[:, None] * np.array([[-1.0], [1.0]])  # outward
        ends.append((xy, out))
    scale = max(1.0, max(float(np.abs(xy).max()) for xy, _ in ends))
    result = []
    for k, (xy, out) in enumerate(ends):
        if np.hypot(*(xy[0] - xy[1])) <= 1e-12 * scale:
            result.append([])
            continue
        keep = []
        for i in range(2):
            smooth = any(np.hypot(*(xy[i] - oxy[j])) <= 1e-9 * scale
                         and float(out[i] @ -oout[j]) > math.cos(SMOOTH_JOINT)
                         for m, (oxy, oout) in enumerate(ends) if m != k for j in range(2))
            if not smooth:
                keep.append(xy[i].copy())
        result.append(keep)
    return result


#: growth of the normal size across one band of :meth:`BoundaryLayer.area_lower_bound`
BAND_GROWTH = 1.25
#: chord error of the polylines of :meth:`BoundaryLayer.area_lower_bound`, relative to the
#: layer's normal size (samples per piece capped at ``BOUND_SAMPLES``; the bound adds the
#: chord error it measures, so a cap only weakens it)
BOUND_SAG, BOUND_SAMPLES = 1.0, 200_001
#: ratio of the widths at which :class:`_Deficits` measures a strip with shapely
CHECKPOINT = 4.0


def _polyline(curve, ta: float, tb: float, n: int):
    """``curve`` on ``[ta, tb]`` as a LineString of ``n`` points and its chord error (twice
    the largest distance from a chord's midpoint to the curve at the middle parameter)."""
    from shapely.geometry import LineString
    t = np.linspace(ta, tb, n)
    xy = np.asarray(curve.point(t), dtype=float).reshape(-1, 2)
    mid = np.asarray(curve.point(0.5 * (t[1:] + t[:-1])), dtype=float).reshape(-1, 2)
    sag = 2.0 * float(np.hypot(*(mid - 0.5 * (xy[1:] + xy[:-1])).T).max())
    return LineString(xy), sag


def _samples_for(curve, ta: float, tb: float, sag: float) -> int:
    """Samples of ``curve`` on ``[ta, tb]`` for a chord error about ``sag`` (from the
    error of 257 samples: the error falls with the square of the spacing)."""
    _, coarse = _polyline(curve, ta, tb, 257)
    return int(np.clip(256 * np.sqrt(coarse / max(sag, 1e-300)) + 1, 257, BOUND_SAMPLES))


def _layer_curves(domain, curves, sag: float, reach: float) -> list:
    """For each domain curve among the layer's ``curves`` (matched by identity) with a
    region on a side: ``(line, sag, sides, others)``, the curve as a polyline of chord error
    about ``sag``, ``sides`` the signs of its single-sided buffers (1 left, -1 right) that
    face a region, ``others`` ``(line, sag)`` of the other curves within ``reach`` of it."""
    layer = {id(c) for c in curves}
    dc = list(getattr(domain, "curves", []))
    if not hasattr(domain, "piece_curve") or not any(id(c) in layer for c in dc):
        return []
    pc = np.asarray(domain.piece_curve)
    lines = []
    for i, c in enumerate(dc):
        mine = pc == i
        sides = [side for side, regions in ((1, domain.piece_left_region), (-1, domain.piece_right_region))
                 if (np.asarray(regions)[mine] >= 0).any()] if id(c) in layer else []
        n = _samples_for(c, c.t0, c.t1, sag) if sides else 257
        line, err = _polyline(c, c.t0, c.t1, n)
        lines.append((line, err, sides))
    out = []
    for k, (line, err, sides) in enumerate(lines):
        if sides:
            near = line.buffer(reach + err)
            others = [(o, e) for j, (o, e, _) in enumerate(lines) if j != k and o.intersects(near)]
            out.append((line, err, sides, others))
    return out


class _Deficits:
    """What the strips of a layer curve's closed-form area lack inside the domain, measured
    with shapely at checkpoint widths ``CHECKPOINT`` times apart; :meth:`at` gives, for a
    width ``r``, the deficit at the first checkpoint at or beyond it (deficits grow with
    the width: more of the strip lies near other curves, or over itself)."""

    def __init__(self, line, sides, others, sag: float, formula):
        self.line, self.sides, self.others, self.sag, self.formula = line, sides, others, sag, formula
        self.done = {}

    def at(self, r: float) -> float:
        c = CHECKPOINT ** math.ceil(math.log(r) / math.log(CHECKPOINT) - 1e-12)
        if c not in self.done:
            self.done[c] = max(sum(self.formula(c) - _strip_area(self.line, c, side, self.others, self.sag)
                                   for side in self.sides), 0.0)
        return self.done[c]


def _turning(line) -> float:
    """``sum tan(|theta_i| / 2)`` over the vertices of polyline ``line``, ``theta_i`` the
    turning angle there."""
    xy = np.asarray(line.coords, dtype=float)
    d = np.diff(xy, axis=0)
    a = np.abs(np.angle(np.exp(1j * np.diff(np.arctan2(d[:, 1], d[:, 0])))))
    return float(np.tan(0.5 * np.minimum(a, 0.999 * np.pi)).sum())


def _strip_area(line, r: float, side: int, others, sag: float) -> float:
    """Area of the one-sided strip of width ``r`` on ``side`` of ``line``, less the points
    within ``r`` (plus their chord error) of the ``others`` lines."""
    strip = line.buffer(side * r, single_sided=True)
    for o, e in others:
        strip = strip.difference(o.buffer(r + e + sag))
    return float(strip.area)


def boundary_layer(curves: Sequence, h_normal: float, h_tangent: float, growth: float, *,
                   thickness: Optional[float] = None,
                   gradation: float = DEFAULT_GRADATION) -> BoundaryLayer:
    """Metric refined across ``curves`` in a layer, imposing only graded growth beyond it.

    In the layer (distance ``d`` up to ``thickness``): normal size ``h_normal + (growth-1) d``
    capped at ``h_tangent``, tangential size ``h_tangent`` (length units).  ``thickness``
    defaults to where the normal size reaches ``h_tangent``; with ``growth == 1`` it must be
    given.  Beyond it the sizes grow by ``ln(gradation)`` per unit of metric length (the
    gradation bound's rate), so that ``intersect(base, boundary_layer(...))`` is the base
    metric once the grown sizes pass the base's.  :class:`MetricError` names a bad value.
    """
    return BoundaryLayer(curves, h_normal, h_tangent, growth, thickness=thickness, gradation=gradation)


def contains_layer(metric) -> bool:
    """Whether ``metric`` is a :class:`BoundaryLayer` or intersects or clamps one (through
    :class:`~.fields.Intersection` and :class:`~.fields.Clamped`; a plain callable is opaque)."""
    if isinstance(metric, BoundaryLayer):
        return True
    if isinstance(metric, Intersection):
        return any(contains_layer(m) for m in metric.metrics)
    return isinstance(metric, Clamped) and contains_layer(metric.metric)


def with_graded_layers(metric, beta: float):
    """``metric`` with each :class:`BoundaryLayer` in it (through :class:`~.fields.Intersection`
    and :class:`~.fields.Clamped`) replaced by its :meth:`~BoundaryLayer.graded_form`:
    never coarser than ``metric``; ``metric`` itself when it holds no layer."""
    if isinstance(metric, BoundaryLayer):
        return metric.graded_form(beta)
    if isinstance(metric, Intersection) and contains_layer(metric):
        return Intersection([with_graded_layers(m, beta) for m in metric.metrics])
    if isinstance(metric, Clamped) and contains_layer(metric.metric):
        return Clamped(with_graded_layers(metric.metric, beta), *metric.bounds)
    return metric
