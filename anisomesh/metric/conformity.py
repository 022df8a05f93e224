"""Tangential sizes that let straight-sided anisotropic elements follow curved curves.

A metric that is thin across a curved curve and long along it (a boundary layer on a fillet,
a strongly anisotropic constant metric around a hole) asks for curve edges whose sagitta is
many element thicknesses: an edge of metric length 1 along a curve of curvature ``kappa``
bulges ``kappa L^2 / 8`` away from its chord (``L`` its length), which is

    s_M = kappa sqrt(n^T M n) / (8 t^T M t)

metric units across (``t``, ``n`` the unit tangent and normal, ``M`` the metric there).  In the
metric's own space such a curve turns within a fraction of an element, like a corner, and the
refiner resolves it by splitting the curve and packing sites along it until its pieces are
straight there: campaign seed 9 (a 114:1 layer on a B-spline of radius 0.15) made 26,463
triangles, 7.1 times its expected count, with curve edges 1/16 of the tangential size asked
for.  Asking instead, on the curve, for the tangential component

    t^T M t >= kappa sqrt(n^T M n) / (8 SAGITTA)

(``SAGITTA`` metric units of bulge per unit edge) keeps every curve edge nearly straight in
the metric; the same case then makes 4,244 triangles (1.4 times its expected count, the metric
now finer along the curve) in 70 % of the time.  The bound is set only on curves where a unit
edge would bulge more than ``APPLY_ABOVE``, i.e. where the metric is much finer across a curve
than along it relative to the curve's radius (an isotropic size ``h`` only on radii below
``h / 8``, where one edge would span more than a full turn).

The bound is set on the curves (sampled densely in their parameter, the metric evaluated at
the samples) and grows away from them by the gradation law, ``h_t(foot) (1 + ln(beta) d /
L(foot))`` at distance ``d``, over a length ``L`` that depends on what the metric does off the
curve.  Where its size across the curve grows away from it (a layer, which follows the curve
with all its rows), ``L = h_t`` itself, i.e. ``h_t + ln(beta) d``: the rows off the wall need
the bound too (seed 9: 4,244 triangles, 1.4 times its expected count; 11,798 when it faded
within a few rows).  Where it does not (a uniformly thin metric, whose elements away from the
curve need not follow it), ``L = h_n``, the size across: the bound fades within a few dozen
elements across (campaign seeds 246, 310, 390 at 88:1 to 209:1: 1,705, 1,749 and 1,321
triangles, 1.3, 1.2 and 0.85 times those made without the bound, where grown in plain length
it reached across the domain and doubled them).  Between the two, ``L`` is interpolated in
log by how much the size across grows ``LAYER_PROBE`` sizes off the curve.  The bound
constrains the size along the curve's tangent only (across it, it asks for nothing).
:func:`conform_to_curves` returns the base metric itself when the bound binds nowhere, so
metrics that need nothing are meshed exactly as before.
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from .check import check_metric
from .curvature import STRAIGHT_TURN, curvature_of
from .fields import Intersection, Metric, MetricFn, as_metric
from .growth import UNCONSTRAINED, growth_rate
from .nearest import CurveProjector
from .tensors import sizes_to_tensor

#: bulge, in metric units across the curve, of a curve edge one metric unit long that the
#: bound asks for (campaign seed 9, whose unit edges bulged up to 4.8, with the bound grown in
#: plain length: 1.5x its expected count at 0.25, 2.8x at 0.5, 4.7x at 1, 7.1x without it)
SAGITTA = 0.25
#: the bulge of a unit edge along the wall that the bound asks for, and from which it is set,
#: where the metric is a layer on the curve.  Its rows follow the curve, so the tensors of two
#: neighbours in a row, ``h_t`` apart, differ in direction by ``kappa h_t``, and their
#: relative distortion (``kappa h_t^2 / h_n``, the curve's curvature in the metric) is 8 times
#: the bulge: 2 at ``SAGITTA``, a wall that turns by two radians per element in the metric,
#: which refinement resolved by packing sites along the wall until neighbours agreed
#: (campaign seed 233, a 7,022:1 layer on a Bezier of curvature about 0.6: 31,180
#: insertions, clusters of triangles 0.01-0.05 units long at the wall, 126 too small for
#: floating point; seed 89, 4,937:1: 1.78x its expected count).  At 1/16 (0.5 radians per
#: element) 233 meshes, at 1.48x, and 89 at 1.28x, with a third to a quarter of the
#: insertions; the layers of the campaign have from 4% fewer to 32% more triangles, each
#: fewer insertions and less CPU (seeds 9, 73, 89, 105, 233, 281, 297, 313, 345, 361, 393)
LAYER_SAGITTA = 1.0 / 16.0
#: a uniformly thin metric gets the bound only on curves where some unit edge would bulge more
#: than this: below it the refiner follows the curve without a cascade of splits (the bench's
#: ``curves``, 0.78 on its inner circle, meshes at 1.0x its expected count), and a constant
#: metric stays constant (its meshing is then 2x faster).  A layer gets it from ``LAYER_SAGITTA`` on:
#: its rows follow the curve, and seed 345 (a 117:1 layer on an arc of radius 2, bulge 0.63)
#: made 5,857 triangles, 4.8x its expected count, without the bound and 1,681 with it
APPLY_ABOVE = 1.0
#: samples of each curve on which the bound is set: about this many per tangential size the
#: bound asks for, clipped to [MIN_SAMPLES, MAX_SAMPLES]
SAMPLES_PER_SIZE = 8
MIN_SAMPLES, MAX_SAMPLES = 257, 20001
#: a layer is told from a uniformly thin metric by the metric's size across the curve this many
#: of those sizes away from it: doubled there (a layer of growth 1.2 is, 2.07x) the bound
#: fades with the distance (length units), the same there, with the distance in sizes across
LAYER_PROBE = 4.0
#: the bound must be finer than the metric's own tangential size by this factor somewhere
#: before it is applied at all
BINDS = 1.0 + 1e-9


def _frames(curve, t: np.ndarray):
    """Points, unit tangents, unit normals and curvatures of ``curve`` at parameters ``t``."""
    z = np.asarray(curve.point(t), float).reshape(-1, 2)
    d = np.asarray(curve.derivative(t), float).reshape(-1, 2)
    tangent = d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-300)[:, None]
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    return z, tangent, normal, curvature_of(curve, t)


def _bound_on(metric: Metric, curve, t: np.ndarray, box: np.ndarray):
    """At parameters ``t`` of ``curve``: the tangential size ``h`` the bound asks for (inf
    where the metric's own tangential size is already within it), the length over which it
    grows by ``1 + ln(beta)`` (see the module docstring), and the largest ratio of a unit
    edge's bulge there under ``metric`` to the bulge that sets the bound (``APPLY_ABOVE`` for
    a uniformly thin metric, ``SAGITTA`` for a layer, interpolated in log between).  The
    metric is asked for nothing outside ``box`` (lower and upper corners: the curves' bounding
    box)."""
    z, tangent, normal, kappa = _frames(curve, t)
    M = check_metric(metric(z), z)
    along = np.einsum("ki,kij,kj->k", tangent, M, tangent)
    across = np.einsum("ki,kij,kj->k", normal, M, normal)
    bulge = kappa * np.sqrt(across) / (8.0 * along)
    h_n = 1.0 / np.sqrt(across)
    # does the metric's size across the curve grow away from it (a layer on the curve)?
    step = LAYER_PROBE * h_n[:, None] * normal
    grown = [1.0 / np.sqrt(np.einsum("ki,kij,kj->k", normal, check_metric(metric(q), q), normal))
             for q in (np.clip(z + step, *box), np.clip(z - step, *box))]
    layer = np.clip(np.log(np.maximum(*grown) / h_n) / np.log(2.0), 0.0, 1.0)
    # the bulge asked for: SAGITTA for a uniformly thin metric, LAYER_SAGITTA for a layer
    sagitta = np.exp((1.0 - layer) * np.log(SAGITTA) + layer * np.log(LAYER_SAGITTA))
    need = bulge * along / sagitta
    h = np.where(need > along * BINDS, 1.0 / np.sqrt(np.maximum(need, 1e-300)), np.inf)
    reach = np.exp((1.0 - layer) * np.log(h_n) + layer * np.log(np.minimum(h, 1.0 / np.sqrt(along))))
    # how far past the bulge that starts the bound it goes: > 1 somewhere sets the bound
    threshold = np.exp((1.0 - layer) * np.log(APPLY_ABOVE) + layer * np.log(LAYER_SAGITTA))
    return h, reach, float((bulge / threshold).max())


class CurveBound(Metric):
    """The tangential size bound of the module docstring, as a metric (see
    :func:`conform_to_curves`); ``curves`` are those where it binds, ``samples[k]`` the
    parameters of curve k where it is set, ``log_h[k]`` and ``log_reach[k]`` the logs of the
    size asked for and of the length over which it grows by ``1 + ln(beta)`` there."""

    def __init__(self, curves: Sequence, samples: Sequence[np.ndarray], sizes: Sequence[np.ndarray],
                 reach: Sequence[np.ndarray], rate: float, unconstrained: float,
                 projector: Optional[CurveProjector] = None):
        self.curves, self.samples = list(curves), list(samples)
        self.log_h = [np.log(np.minimum(h, unconstrained)) for h in sizes]
        self.log_reach = [np.log(r) for r in reach]
        self.rate, self.unconstrained = rate, unconstrained
        self.h_min = float(min(np.exp(lh).min() for lh in self.log_h))
        self.h_max = None
        self._projector = projector if projector is not None else CurveProjector(self.curves, spacing=self.h_min)

    def _eval(self, pts: np.ndarray) -> np.ndarray:
        d, _, tangent, which, t = self._projector.locate(pts)
        h, reach = np.empty(len(pts)), np.empty(len(pts))
        for k in np.unique(which):
            sel = which == k
            h[sel] = np.exp(np.interp(t[sel], self.samples[k], self.log_h[k]))
            reach[sel] = np.exp(np.interp(t[sel], self.samples[k], self.log_reach[k]))
        h = np.minimum(h * (1.0 + self.rate * d / reach), self.unconstrained)
        angle = np.arctan2(tangent[:, 1], tangent[:, 0])
        return sizes_to_tensor(h, np.full(len(pts), self.unconstrained), angle)

    def describe(self) -> str:
        return f"curve-conforming tangential sizes on {len(self.curves)} curve(s), from {self.h_min:.3g}"


def _samples_for(metric: Metric, curve, box: np.ndarray) -> Optional[np.ndarray]:
    """Parameters of ``curve`` dense enough for its bound, or None when the curve is straight
    or the bound binds nowhere on a first probe of it."""
    t0, t1 = float(curve.t0), float(curve.t1)
    probe = np.linspace(t0, t1, MIN_SAMPLES)
    z = np.asarray(curve.point(probe), float).reshape(-1, 2)
    length = float(np.hypot(*np.diff(z, axis=0).T).sum())
    if curvature_of(curve, probe).max() * length <= STRAIGHT_TURN:
        return None
    h, _, bulge = _bound_on(metric, curve, probe, box)
    if bulge <= 1.0:
        return None
    n = int(np.clip(np.ceil(SAMPLES_PER_SIZE * length / h.min()) + 1, MIN_SAMPLES, MAX_SAMPLES))
    return np.linspace(t0, t1, n)


def _bounding_box(curves: Sequence) -> np.ndarray:
    """Lower and upper corners (2, 2) of the curves' bounding box (sampled)."""
    xy = np.concatenate([np.asarray(c.point(np.linspace(float(c.t0), float(c.t1), MIN_SAMPLES)), float).reshape(-1, 2)
                         for c in curves])
    return np.stack([xy.min(axis=0), xy.max(axis=0)])


def conform_to_curves(metric: MetricFn, curves: Sequence, gradation: Optional[float] = None) -> MetricFn:
    """``metric`` intersected with the tangential size bound of the module docstring on
    ``curves`` (grown by ``ln(gradation)`` per unit length away from them; None: the default
    gradation), or ``metric`` itself, untouched, when the bound binds nowhere."""
    base = as_metric(metric)
    bound_curves, samples, sizes, reach = [], [], [], []
    box = _bounding_box(curves)
    for curve in curves:
        t = _samples_for(base, curve, box)
        if t is None:
            continue
        h, h_reach, bulge = _bound_on(base, curve, t, box)
        if bulge > 1.0:
            bound_curves.append(curve)
            samples.append(t)
            sizes.append(h)
            reach.append(h_reach)
    if not bound_curves:
        return metric
    # "no constraint" across, as the other local sizes take it (growth.UNCONSTRAINED)
    unconstrained = UNCONSTRAINED * max(float(np.hypot(*(box[1] - box[0]))), 1e-300)
    bound = CurveBound(bound_curves, samples, sizes, reach, growth_rate(gradation, "curve conformity"), unconstrained,
                       projector=_projector_onto(base, bound_curves))
    return Intersection([base, bound])


def _projector_onto(metric: Metric, curves: Sequence) -> Optional[CurveProjector]:
    """The curve projector of a part of ``metric`` (a boundary layer's, say) onto exactly
    ``curves`` (the same objects in the same order), or None.  The bound then projects with
    it, and a point set the part has just projected is not projected again
    (:data:`.nearest.SHARED_POINTS`)."""
    projector = getattr(metric, "_projector", None)
    if isinstance(projector, CurveProjector) and len(projector.curves) == len(curves) \
            and all(a is b for a, b in zip(projector.curves, curves)):
        return projector
    for part in getattr(metric, "metrics", None) or []:
        found = _projector_onto(part, curves)
        if found is not None:
            return found
    return None
