"""Metrics from solution fields: ``from_field`` turns nodal values into an adapted metric.

Continuous-mesh theory (Loseille & Alauzet, "Continuous mesh framework", SIAM J. Numer.
Anal. 2011): for P1 interpolation of ``u`` the metric that minimises the L^p norm of the
interpolation error for a given complexity ``C = ∫ sqrt(det M) dA`` is, in 2-D,

    M_p = D · det|H|^(-1/(2p+2)) · |H|,

``|H|`` the recovered Hessian with its eigenvalues replaced by their absolute values and
``D`` the global constant that sets the complexity.  ``p = inf`` gives ``M = D |H|`` (the
L^inf metric: plain Hessian scaling).  Smaller ``p`` moves nodes from the strongest features
to the weaker ones.

Steps: recover the Hessians (:func:`anisomesh.metric.recovery.recover_hessian`); per field,
``|H|`` divided by the field's range (so several fields of different units weigh by relative
error) with its eigenvalues floored (below); the L^p factor; the fields' metrics intersected
(the smaller size wins); ``D`` chosen for ``target`` triangles; sizes clamped and
anisotropy capped.

Regularisation: a zero Hessian (a linear field, a flat region) would ask for infinite sizes.
Each field's eigenvalues are floored at ``EIG_FLOOR_REL`` times the field's largest
eigenvalue over the mesh, and at ``EIG_FLOOR_ABS / diameter^2`` (in units of the field's
range), so a linear field gets a uniform isotropic metric and a flat region sizes at most
``EIG_FLOOR_REL^(-p/(2p+2))`` times the finest (1000 for p = 2, 31623 for p = inf; the
L^p factor compresses the eigenvalue range, so the floor must be far below the largest
eigenvalue: 1e-4 capped the size ratio at 22 for p = 2 and cost the exponential layer of
the accuracy study a third of its accuracy).  Sizes are also capped at the source mesh's
bounding-box diagonal when ``h_max`` is not given.

Goal weights (``weights``): nodal weights ``w >= 0`` multiply every field's ``|H|`` before the
L^p factor, so the metric minimises the L^p norm of ``w`` times the interpolation error: the
goal-oriented form of the continuous-mesh metric (Loseille, Dervieux & Alauzet, "Fully
anisotropic goal-oriented mesh adaptation for 3D steady Euler equations", J. Comput. Phys.
2010, weight the Hessian by the adjoint the same way).  :func:`peak_weights` are the weights of
a *peak* goal, the largest value of the field (a peak stress): ``(|v| / max|v|)^power``, large
where the field is near its peak and small where it is far below it; no length scale, so
several peaks of about the same height (symmetric notches) are all weighted.  Why a power of
the value and not an adjoint: the error of a peak comes from where the field is near the peak
(its neighbourhood, the load path into it), and a FEM result gives no adjoint; ``power`` sets
how strongly the nodes gather there (:data:`PEAK_POWER`, measured in ``bench/fem``).

Normalisation: ``target`` is a number of triangles, counted as
:func:`anisomesh.metric.expected_count` counts them (unit triangles of the metric over the
source mesh's region).  :func:`anisomesh.generate` grades the metric (``gradation``, default
:data:`anisomesh.defaults.DEFAULT_GRADATION`), which adds triangles, most where the metric
changes fast; so ``D`` is found by secant steps on ``log D`` against the expected count of
the metric *after* that gradation, which is what ``generate`` then meshes (it makes 0.93 to
1.06 times the expected count on the reference cases).  Converting from nodes: a tria3 mesh
has about 2 triangles per node, a tria6 mesh about 0.5 triangles per node.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike

from ..defaults import DEFAULT_GRADATION
from ..errors import MetricError
from .count import UNIT_TRIANGLE_AREA, expected_count
from .gradation import graded
from .locate import outline_polygons
from .nodal import NodalMetric
from .recovery import check_mesh, recover_hessian
from .tensors import eig_abc, intersect_abc, join, split

#: default exponent of :func:`peak_weights`: on the FEM bench's three problems (tria6, peak
#: von Mises, 700-1000 nodes) 2 and 4 gave peak errors alike and far below those without
#: weights (README, "FEM accuracy per node"); 2 is the milder (more nodes stay on the load path)
PEAK_POWER = 2.0
#: eigenvalue floor relative to the field's largest eigenvalue over the mesh
EIG_FLOOR_REL = 1e-9
#: absolute eigenvalue floor, in units of (field range) / (mesh diameter)^2
EIG_FLOOR_ABS = 1e-6
#: the graded expected count is matched to ``target`` within this relative tolerance
COUNT_RTOL = 0.02
#: at most this many gradations (each costs a background grid) while matching the count
MAX_COUNT_STEPS = 5
#: background grid nodes of the gradations that estimate the count
COUNT_GRID_NODES = 10_000
#: and at most this many sweep passes (the count settles long before the sweeps stop changing)
COUNT_GRADE_PASSES = 3


def _abs_hessian(H: np.ndarray, span: float, diameter: float):
    """``(l1, l2, theta)`` of ``|H| / span`` (eigenvalues floored, see the module docstring)."""
    lam1, lam2, theta = eig_abc(*split(H / span))
    lam1, lam2 = np.abs(lam1), np.abs(lam2)
    floor = max(EIG_FLOOR_REL * float(max(lam1.max(), lam2.max())), EIG_FLOOR_ABS / diameter ** 2)
    return np.maximum(lam1, floor), np.maximum(lam2, floor), theta


def _rotate(l1: np.ndarray, l2: np.ndarray, theta: np.ndarray):
    """Components of ``R(theta) diag(l1, l2) R(theta)^T``."""
    co, si = np.cos(theta), np.sin(theta)
    return l1 * co * co + l2 * si * si, (l1 - l2) * co * si, l1 * si * si + l2 * co * co


def _shape_metric(H: np.ndarray, vals: np.ndarray, p: float, diameter: float,
                  weights: Optional[np.ndarray] = None):
    """The unscaled metric ``det|wH|^(-1/(2p+2)) |wH|`` of every field, intersected; (a, b, c)."""
    abc = None
    for j in range(vals.shape[1]):
        span = float(vals[:, j].max() - vals[:, j].min())
        span = span if span > 0.0 else max(float(np.abs(vals[:, j]).max()), 1.0)
        Hj = H[:, j] if weights is None else H[:, j] * weights[:, None, None]
        l1, l2, theta = _abs_hessian(Hj, span, diameter)
        factor = 1.0 if math.isinf(p) else (l1 * l2) ** (-1.0 / (2.0 * p + 2.0))
        cur = _rotate(l1 * factor, l2 * factor, theta)
        abc = cur if abc is None else intersect_abc(*abc, *cur)
    return abc


def _clamped(abc, scale: float, h_min: Optional[float], h_max: float,
             max_ratio: Optional[float]) -> np.ndarray:
    """Tensors ``scale * M`` with sizes clamped to ``[h_min, h_max]`` and the size ratio
    capped at ``max_ratio`` (the small eigenvalue raised)."""
    a, b, c = (scale * v for v in abc)
    l1, l2, theta = eig_abc(a, b, c)                      # l1 >= l2
    hi = np.inf if h_min is None else h_min ** -2
    l1, l2 = np.clip(l1, h_max ** -2, hi), np.clip(l2, h_max ** -2, hi)
    if max_ratio is not None:
        l2 = np.maximum(l2, l1 / max_ratio ** 2)
    return join(*_rotate(l1, l2, theta))


def _mesh_count(M: np.ndarray, corners: np.ndarray, areas: np.ndarray) -> float:
    """Unit triangles of nodal tensors ``M`` over the mesh (sqrt(det) averaged per triangle)."""
    dens = np.sqrt(np.maximum(M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] ** 2, 0.0))
    return float((dens[corners].mean(axis=1) * areas).sum() / UNIT_TRIANGLE_AREA)


def _check_options(target, norm, h_min, h_max, max_ratio):
    def positive(v, name):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not (math.isfinite(float(v)) and float(v) > 0.0):
            raise MetricError(f"from_field: {name} must be a finite number > 0, got {v!r}")
        return float(v)
    target = positive(target, "target")
    if isinstance(norm, bool) or not isinstance(norm, (int, float, np.integer, np.floating)) \
            or not (float(norm) > 0.0):
        raise MetricError(f"from_field: norm must be a number p > 0 (or math.inf), got {norm!r}")
    h_min = None if h_min is None else positive(h_min, "h_min")
    h_max = None if h_max is None else positive(h_max, "h_max")
    if h_min is not None and h_max is not None and h_min > h_max:
        raise MetricError(f"from_field: h_min = {h_min!r} is larger than h_max = {h_max!r}")
    max_ratio = None if max_ratio is None else positive(max_ratio, "max_ratio")
    if max_ratio is not None and max_ratio < 1.0:
        raise MetricError(f"from_field: max_ratio must be >= 1 (largest/smallest size), got {max_ratio!r}")
    return target, float(norm), h_min, h_max, max_ratio


def peak_weights(values: ArrayLike, power: float = PEAK_POWER) -> np.ndarray:
    """Nodal weights of a peak goal for :func:`from_field`: ``(|v| / max|v|)^power`` of the
    first field ``v`` of ``values`` ((N,) or (N, k): its first column), in [0, 1], 1 at the peak.

    ``power`` >= 0 (0: all weights 1, no goal).  Raises :class:`MetricError` for a power that
    is not a finite number >= 0, non-finite values, or a field that is zero everywhere.
    """
    if isinstance(power, bool) or not isinstance(power, (int, float, np.integer, np.floating)) \
            or not (math.isfinite(float(power)) and float(power) >= 0.0):
        raise MetricError(f"peak_weights: power must be a finite number >= 0, got {power!r}")
    v = np.asarray(values, dtype=float)
    v = np.abs(v if v.ndim == 1 else v[:, 0])
    top = float(v.max()) if v.size else 0.0
    if not (np.isfinite(v).all() and top > 0.0):
        raise MetricError("peak_weights: the field must be finite and not zero everywhere")
    return (v / top) ** float(power)


def _check_weights(weights, n: int) -> Optional[np.ndarray]:
    """``weights`` as a float (n,) array of finite values >= 0, not all zero (None stays None)."""
    if weights is None:
        return None
    w = np.asarray(weights, dtype=float)
    if w.shape != (n,):
        raise MetricError(f"from_field: weights must have shape ({n},) (one per point), got {w.shape}")
    if not (np.isfinite(w).all() and (w >= 0.0).all() and (w > 0.0).any()):
        raise MetricError("from_field: weights must be finite, >= 0 and not all zero")
    return w


def from_field(points: ArrayLike, triangles: ArrayLike, values: ArrayLike, *, target: float,
               norm: float = 2.0, h_min: Optional[float] = None, h_max: Optional[float] = None,
               max_ratio: Optional[float] = None, weights: Optional[ArrayLike] = None) -> NodalMetric:
    """The adapted metric of nodal fields on a mesh, for about ``target`` triangles.

    Parameters
    ----------
    points : (N, 2) node coordinates (length units).
    triangles : (T, 3) tria3, or (T, 6) tria6 with corners first then the mid-side nodes in
        FEM order (n0 n1 n2, mid n0n1, mid n1n2, mid n2n0: FreeCAD/CalculiX order).
    values : (N,) one field or (N, k) k fields at the nodes; the metrics of the fields are
        intersected (each field weighted by its own range, i.e. by relative error).
    target : number of triangles the metric asks for, counted after ``generate``'s default
        gradation (see the module docstring); from a node count: tria3 about 2 triangles
        per node, tria6 about 0.5 triangles per node.
    norm : ``p`` of the L^p norm of the interpolation error the metric is optimal for
        (Loseille-Alauzet): ``M = D det|H|^(-1/(2p+2)) |H|``.  The default ``p = 2`` is the
        L2 norm, the one the accuracy study measures and the usual energy-like choice: it
        still refines strong features (stress peaks, layers) but keeps nodes on the weaker
        ones, where ``math.inf`` (``M = D |H|``, plain Hessian scaling) puts nearly all of
        them on the strongest feature and ``p = 1`` spreads them more evenly.
    h_min, h_max : clamp the sizes (length units); ``h_max`` defaults to the source mesh's
        bounding-box diagonal.
    max_ratio : cap of the anisotropy, largest over smallest size (>= 1; 1 gives an
        isotropic metric); the small eigenvalue is raised.
    weights : optional (N,) nodal weights >= 0 of the error (a goal, see the module docstring
        and :func:`peak_weights`); None weighs the whole mesh alike.

    Returns a :class:`NodalMetric` on the source mesh (tensors at every node, mid-side nodes
    included), ready for :func:`anisomesh.generate`.  Deterministic.  Raises
    :class:`MetricError` for bad input (shapes, NaN, fewer than 6 nodes, bad options).
    """
    pts, tri, vals = check_mesh(points, triangles, values, "from_field")
    target, p, h_min, h_max, max_ratio = _check_options(target, norm, h_min, h_max, max_ratio)
    corners = tri[:, :3]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    diameter = float(np.hypot(*(hi - lo)))
    if not diameter > 0.0:
        raise MetricError("from_field: all points coincide")
    if h_max is None:
        h_max = diameter if h_min is None else max(diameter, h_min)
    w = _check_weights(weights, len(pts))
    abc = _shape_metric(recover_hessian(pts, tri, vals), vals, p, diameter, w)
    e1, e2 = pts[corners[:, 1]] - pts[corners[:, 0]], pts[corners[:, 2]] - pts[corners[:, 0]]
    areas = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    bounds = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
    polygons = outline_polygons(pts, corners)

    def build(log_scale: float) -> NodalMetric:
        return NodalMetric(pts, tri, _clamped(abc, math.exp(log_scale), h_min, h_max, max_ratio),
                           label=f"from_field p={p:g} target={target:g}")

    def graded_count(metric: NodalMetric) -> float:
        return float(expected_count(graded(metric, DEFAULT_GRADATION, bounds, max_nodes=COUNT_GRID_NODES,
                                           max_passes=COUNT_GRADE_PASSES), polygons))

    # the ungraded count, on the source mesh, by bisection in log D (cheap: nodal arrays only)
    base = _mesh_count(join(*abc), corners, areas)
    lo_s = hi_s = math.log(target / base)
    while _mesh_count(_clamped(abc, math.exp(lo_s), h_min, h_max, max_ratio), corners, areas) > target \
            and hi_s - lo_s < 200.0:
        lo_s -= 2.0
    while _mesh_count(_clamped(abc, math.exp(hi_s), h_min, h_max, max_ratio), corners, areas) < target \
            and hi_s - lo_s < 200.0:
        hi_s += 2.0
    for _ in range(50):
        mid = 0.5 * (lo_s + hi_s)
        if _mesh_count(_clamped(abc, math.exp(mid), h_min, h_max, max_ratio), corners, areas) < target:
            lo_s = mid
        else:
            hi_s = mid
    # secant steps on log D against the log of the graded count
    xs = [0.5 * (lo_s + hi_s)]
    metric = build(xs[0])
    ys = [math.log(graded_count(metric) / target)]
    for _ in range(MAX_COUNT_STEPS - 1):
        if abs(ys[-1]) <= math.log1p(COUNT_RTOL):
            break
        if len(xs) == 1 or ys[-1] == ys[-2]:
            step = -ys[-1]  # the count is about proportional to D
        else:
            step = -ys[-1] * (xs[-1] - xs[-2]) / (ys[-1] - ys[-2])
        xs.append(xs[-1] + float(np.clip(step, -3.0, 3.0)))
        metric = build(xs[-1])
        ys.append(math.log(graded_count(metric) / target))
    best = int(np.argmin(np.abs(ys)))
    return metric if best == len(xs) - 1 else build(xs[best])
