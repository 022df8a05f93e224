"""``generate``: the meshing pipeline of docs/design.md section 3.

(a) the Domain has validated and preprocessed the PRCG; (b) the metric is checked and its
gradation bounded; (c) curves are seeded at about unit metric length with parameters found on
the exact curves; (d) the initial dual is built in bulk (Delaunay in mapped coordinates, then
anisotropic flips) and every curve piece is made an edge; (e) Voronoi refinement; (f) regions
by flood fill; the caller verifies with :func:`anisomesh.verify`.
"""
from __future__ import annotations

import math
import numbers
import time
from typing import Any, Callable, Optional, Tuple

import numpy as np

from .defaults import DEFAULT_GRADATION, MAX_SITES, MIN_ANGLE, SIZE_BOUND
from .errors import AnisomeshError, Cancelled, MetricError, OptionError, RefinementError, SiteBudgetError
from .mesh import Mesh
from .voronoi.predicates import orient
from .voronoi.refine import RefineOptions, Refiner

ProgressCallback = Callable[[float, str], Optional[bool]]


def _sample_domain(domain, n: int = 40) -> np.ndarray:
    """Points to test the metric on: a grid over the bounding box plus the PRCG vertices."""
    x0, y0, x1, y1 = domain.bbox
    gx, gy = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n))
    return np.vstack([np.column_stack([gx.ravel(), gy.ravel()]), np.asarray(domain.vertices, dtype=float)])


#: largest accepted ``min_angle`` (degrees): every triangle has an angle of at most 60 degrees
#: in any metric, so no mesh can reach a bound of 60 or more (the run would only end at
#: ``max_sites``)
MAX_MIN_ANGLE = 60.0


def _real(value: Any, option: str) -> float:
    """``value`` as a float; :class:`OptionError` for a non-number (bools included) or NaN."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise OptionError(f"{option} must be a number, got {value!r}", option, value)
    out = float(value)
    if math.isnan(out):
        raise OptionError(f"{option} must be a number, got NaN", option, value)
    return out


def _positive(value: Any, option: str) -> float:
    """``value`` as a finite float > 0, else :class:`OptionError` naming ``option``."""
    out = _real(value, option)
    if not (math.isfinite(out) and out > 0.0):
        raise OptionError(f"{option} must be finite and > 0, got {out!r}", option, value)
    return out


def _check_options(metric, min_angle: Any, gradation: Any, max_sites: Any, progress: Any,
                   h_min: Any, h_max: Any, seed: Any, size_bound: Any) -> Tuple[float, Optional[float], int,
                                                                                Optional[float], Optional[float]]:
    """Validate :func:`generate`'s options before any work; return the numeric ones as
    ``(min_angle, gradation, max_sites, h_min, h_max)``.

    Raises :class:`OptionError` naming the argument: a number where one is expected, finite,
    ``0 <= min_angle < 60``, ``gradation`` None or >= 1, ``max_sites`` an integer >= 1,
    ``h_min``/``h_max`` None or > 0 with ``h_min <= h_max``, ``size_bound > 0``, ``seed`` a
    bool, ``progress`` None or callable; :class:`MetricError` when ``metric`` is not callable.
    """
    if not callable(metric):
        raise MetricError(f"the metric must be a callable (N, 2) -> (N, 2, 2), got {type(metric).__name__}")
    angle = _real(min_angle, "min_angle")
    if not 0.0 <= angle < MAX_MIN_ANGLE:
        raise OptionError(f"min_angle must be in [0, {MAX_MIN_ANGLE:g}) degrees, got {angle!r} (every "
                          f"triangle has an angle of at most 60 degrees)", "min_angle", min_angle)
    grade = None if gradation is None else _real(gradation, "gradation")
    if grade is not None and not (math.isfinite(grade) and grade >= 1.0):
        raise OptionError(f"gradation must be None or a finite growth factor >= 1, got {grade!r}",
                          "gradation", gradation)
    if isinstance(max_sites, (bool, np.bool_)) or not isinstance(max_sites, (numbers.Integral, np.integer)) \
            or max_sites < 1:
        raise OptionError(f"max_sites must be an integer >= 1, got {max_sites!r}", "max_sites", max_sites)
    lo = None if h_min is None else _positive(h_min, "h_min")
    hi = None if h_max is None else _positive(h_max, "h_max")
    if lo is not None and hi is not None and lo > hi:
        raise OptionError(f"h_min = {lo!r} is larger than h_max = {hi!r}", "h_min", h_min)
    _positive(size_bound, "size_bound")
    if not isinstance(seed, (bool, np.bool_)):
        raise OptionError(f"seed must be True or False, got {seed!r}", "seed", seed)
    if progress is not None and not callable(progress):
        raise OptionError(f"progress must be None or a callable (fraction, message), got {progress!r}",
                          "progress", progress)
    return angle, grade, int(max_sites), lo, hi


def _clamped(metric, h_min: Optional[float], h_max: Optional[float]):
    """The metric with its sizes clamped to [h_min, h_max] (:class:`~.metric.fields.Clamped`)."""
    if h_min is None and h_max is None:
        return metric
    from .metric.fields import Clamped
    return Clamped(metric, h_min, h_max)


#: smallest size a metric may ask for, relative to the domain's size: the precision nodes are
#: placed on curves with (``verify`` checks 1e-9 x the size); a metric whose size vanishes
#: somewhere (a size expression zero along a line, say) is refused, naming the point
MIN_SIZE = 1e-9



def generate(domain, metric, min_angle: float = MIN_ANGLE, gradation: Optional[float] = DEFAULT_GRADATION,
             max_sites: int = MAX_SITES, progress: Optional[ProgressCallback] = None, *,
             h_min: Optional[float] = None, h_max: Optional[float] = None,
             seed: bool = True, size_bound: float = SIZE_BOUND) -> Mesh:
    """Mesh ``domain`` for ``metric`` by anisotropic Voronoi refinement.

    Parameters
    ----------
    domain : anisomesh.Domain
    metric : callable (N,2) -> (N,2,2) symmetric positive definite tensors
    min_angle : degrees in [0, 60); no triangle has an angle below it measured by any of its
        vertices' metrics, except reported small-input-angle exemptions.  Termination is
        proven up to 14.4 degrees; above, ``max_sites`` bounds the run.
    gradation : bound (>= 1) on size growth per unit metric length (``None`` leaves the metric as
        is: fields that turn or change size fast may then need far more sites than they ask
        for, or stall); the mesh is made for the graded metric, available as ``mesh.metric``,
        after a tangential size bound where a thin metric meets a tight curve
        (:func:`anisomesh.metric.conform_to_curves`: a curve edge one unit long would bulge
        more than a unit across, which straight edges cannot follow at that thinness)
    max_sites : site budget (an integer >= 1); exceeding it raises :class:`SiteBudgetError`
        (with the partial mesh)
    progress : ``progress(fraction, message)``; returning False cancels (:class:`Cancelled`)
    h_min, h_max : clamp the metric's sizes (finite, > 0, ``h_min <= h_max``); sizes the
        metric asks for below ``h_min`` are raised to it, so a size that dips towards zero
        is meshed at ``h_min`` (one that is zero or negative where evaluated stays an error)
    seed : False skips seeding (curves at unit metric length, interior packing) and runs the
        seed paper's algorithm from the bare PRCG, for comparison
    size_bound : largest Voronoi radius, in metric units, that a triangle may have

    The result is deterministic: the same input gives the same mesh.  Every option is checked
    before any work (:class:`~anisomesh.errors.OptionError` names the argument), and so is the
    metric: :class:`MetricError` names a point where it is not SPD, or where its size falls
    below ``MIN_SIZE`` times the domain's size (found by a local search from the samples
    with the smallest sizes: a size that vanishes along a line no sample hits is found too).
    """
    from .metric import Constant, check_metric, check_vanishing, conform_to_curves, expected_count
    from .metric.count import count_lower_bound
    from .metric.turning import grade_for_domain

    t0 = time.perf_counter()
    timings = {}
    min_angle, gradation, max_sites, h_min, h_max = _check_options(
        metric, min_angle, gradation, max_sites, progress, h_min, h_max, seed, size_bound)
    samples = _sample_domain(domain)
    check_metric(np.asarray(metric(samples), dtype=float), samples)
    field = _clamped(conform_to_curves(metric, domain.curves, gradation), h_min, h_max)
    check_vanishing(field, samples, domain.bbox, MIN_SIZE * domain.size, describe=metric)
    timings["check_s"] = time.perf_counter() - t0
    # a lower bound first (no quadrature, no grid): a boundary layer asking for far more
    # than the budget is refused before the gradation grid and the quadrature that cannot
    # resolve it (campaign seed 332: 6.6 million triangles at least, for max_sites 1e6)
    lower = count_lower_bound(metric, domain, h_min)
    _check_budget(lower, max_sites, "at least ")
    if gradation is not None and not isinstance(field, Constant):  # a constant needs no grading
        # with the bound along the long directions, which an oblique thin field's grid cannot
        # carry, and held to the input between the grid's nodes
        field = grade_for_domain(field, gradation, domain, input_metric=_clamped(metric, h_min, h_max))
    timings["grade_s"] = time.perf_counter() - t0 - timings["check_s"]
    timings["grade_compiled"] = bool(getattr(field, "compiled", False))
    t_count = time.perf_counter()
    # the count of the graded field: the cap (``metric.capped``) only trims what lies between
    # the grid's nodes, and the quadrature of the capped field evaluates the input there too
    # (a curve projection per point for a boundary layer: 9-12 s of 29 s on campaign seed 393)
    expected = float(expected_count(getattr(field, "graded", field), domain))
    timings["count_s"] = time.perf_counter() - t_count
    if not np.isfinite(expected):
        raise MetricError("the metric's expected element count is not finite")
    # the graded grid may be too coarse for a thin layer (its count then falls below the bound)
    _check_budget(max(expected, lower), max_sites, "about " if expected >= lower else "at least ")
    opts = RefineOptions(min_angle=min_angle, size_bound=size_bound, max_sites=max_sites,
                         progress=progress, expected=expected,
                         curve_length=1.0 if seed else np.inf, seed_interior=seed)
    ref = Refiner(domain, field, opts)
    try:
        ref.run(lambda fraction, message: _notify(progress, fraction, message))
    except AnisomeshError as exc:
        if hasattr(exc, "mesh") and exc.mesh is None and ref.tri is not None:
            try:  # the partial mesh, when the state has one (curves recovered)
                exc.mesh = _to_mesh(ref, domain, expected, {**timings, **ref.timings})
                exc.mesh.metric = field
            except AnisomeshError:
                exc.mesh = None
        raise
    timings.update(ref.timings)
    timings["total_s"] = time.perf_counter() - t0
    mesh = _to_mesh(ref, domain, expected, timings)
    mesh.metric = field
    _refuse_degenerate(mesh, domain)
    if progress is not None:
        progress(1.0, f"done: {mesh.n_triangles} triangles")
    return mesh


#: a triangle whose area is at most this times the domain's size squared is degenerate in
#: floating point (the verifier's ``triangulation.degenerate`` uses the same floor)
DEGENERATE_AREA = 1e-14


def _refuse_degenerate(mesh: Mesh, domain) -> None:
    """:class:`RefinementError` (with the mesh) when a triangle's area is at most
    ``DEGENERATE_AREA`` times the domain's size squared: sites that close cannot be told
    apart in the coordinates, and a mesh with such triangles fails ``verify``.  Campaign seed
    297 (a 2,000:1 boundary layer, ``h_normal`` 2e-5) ended its refinement with triangles of
    area 5e-14 that chased the graded field's ripple along the wall, 20x below unit length in
    its metric; returning it would hand the caller a mesh that fails its own check."""
    P, T = mesh.points, mesh.triangles
    a, b, c = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]
    area = 0.5 * np.abs(orient(a, b, c))
    tiny = area <= DEGENERATE_AREA * float(domain.size) ** 2
    if tiny.any():
        i = int(np.flatnonzero(tiny)[0])
        x, y = (a[i] + b[i] + c[i]) / 3.0
        raise RefinementError(
            f"refinement made {int(tiny.sum())} triangles too small for floating point (area at most "
            f"{DEGENERATE_AREA:g} x the domain's size squared; the first, area {area[i]:.3g}, at ({x:.6g}, {y:.6g})): "
            "the graded metric varies there faster than its sizes, see mesh.metric", mesh=mesh)


def _check_budget(count: float, max_sites: int, how: str) -> None:
    """:class:`SiteBudgetError` when ``count`` triangles (about half as many sites) exceed
    ``max_sites``; ``how`` says what the count is ("about ", "at least ")."""
    if count / 2.0 > max_sites:
        raise SiteBudgetError(f"the metric asks for {how}{count:.0f} triangles (~{count / 2:.0f} sites), "
                              f"more than max_sites={max_sites}", expected=count)


def _notify(progress: Optional[ProgressCallback], fraction: float, message: str) -> None:
    """Report progress; a callback returning False cancels the run."""
    if progress is not None and progress(fraction, message) is False:
        raise Cancelled("meshing cancelled by the caller")


def _to_mesh(ref: Refiner, domain, expected: float, timings: dict) -> Mesh:
    """Compact the refiner's state into a :class:`Mesh` (sites renumbered in creation order)."""
    res = ref.result()
    tri = res.tri
    used = np.zeros(tri.n, dtype=bool)
    used[res.triangles.ravel()] = True
    for e in res.edges.values():
        used[[e.a, e.b]] = True
    new_id = np.cumsum(used) - 1
    edges = sorted(res.edges.values(), key=lambda e: (e.curve, e.ta))
    E = np.asarray([[new_id[e.a], new_id[e.b]] for e in edges], dtype=np.int64).reshape(-1, 2)
    stats = dict(res.stats)
    stats.update(timings)
    stats.update(n_points=int(used.sum()), n_triangles=int(len(res.triangles)), expected_triangles=expected,
                 exempt_triangles=int(res.exempt.sum()))
    return Mesh(points=tri.P[: tri.n][used].copy(), triangles=new_id[res.triangles].astype(np.int64),
                regions=res.regions.astype(np.int64), edges=E,
                edge_curve=np.asarray([e.curve for e in edges], dtype=np.int64),
                edge_params=np.asarray([[e.ta, e.tb] for e in edges], dtype=float).reshape(-1, 2),
                exempt=res.exempt.astype(bool), curves=list(domain.curves), stats=stats)
