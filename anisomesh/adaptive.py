"""``adapt``: solution-adaptive meshing of analytic or callable fields (``anisomesh.adapt``).

The loop of the continuous-mesh method: mesh, sample the field at the nodes, recover its
Hessians, build the Lp metric for ``target`` triangles (:func:`anisomesh.metric.from_field`),
remesh; repeat.  Every mesh is checked by :func:`anisomesh.verify` against the metric it was
made for (``mesh.metric``); a step whose mesh fails is redone for a slightly smaller target
(``RETRIES``), and when that fails too :class:`~anisomesh.errors.VerificationError` is raised.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional

import numpy as np

from .defaults import MIN_ANGLE
from .errors import Cancelled, MetricError, OptionError, VerificationError
from .metric.count import UNIT_TRIANGLE_AREA

FieldFn = Callable[[np.ndarray], np.ndarray]
ProgressCallback = Callable[[float, str], Optional[bool]]

#: the uniform starting mesh asks for this share of ``target`` triangles
INITIAL_SHARE = 0.25
#: a step whose mesh fails ``verify`` is redone this many times, each time for a target
#: ``RETRY_SHRINK`` smaller (a slightly different metric, hence a different mesh): a
#: workaround for the engine's rare encroached curve edges (issue 13), recorded per step
#: as ``retries`` in the history; the returned meshes are verified either way
RETRIES, RETRY_SHRINK = 2, 0.01


@dataclass
class AdaptResult:
    """The last mesh, the metric it was made for (before gradation: ``mesh.metric`` is the
    graded one) and per step ``history`` entries ``{"step", "triangles", "nodes",
    "seconds", "retries", "error"}`` (``error`` only when an indicator was given; step 0 is
    the start; ``retries``: attempts redone because the mesh failed ``verify``, see
    ``RETRIES``)."""

    mesh: Any
    metric: Any
    history: List[Dict[str, Any]] = field(default_factory=list)


def _sample(f: FieldFn, points: np.ndarray) -> np.ndarray:
    """``f(points)`` as a float (N,) or (N, k) array; :class:`MetricError` otherwise."""
    values = np.asarray(f(points), dtype=float)
    if values.ndim not in (1, 2) or len(values) != len(points):
        raise MetricError(f"adapt: the field must map (N, 2) points to (N,) or (N, k) values, "
                          f"got shape {values.shape} for N = {len(points)}")
    return values


def _uniform(domain, triangles: float):
    """An isotropic constant metric asking for about ``triangles`` over ``domain``."""
    from .metric import constant
    h = math.sqrt(domain.area / (triangles * UNIT_TRIANGLE_AREA))
    return constant(h, h)


def adapt(domain, f: FieldFn, target: float, iterations: int = 3, *, norm: float = 2.0,
          h_min: Optional[float] = None, h_max: Optional[float] = None,
          max_ratio: Optional[float] = None, initial=None,
          progress: Optional[ProgressCallback] = None,
          error: Optional[Callable[[Any], float]] = None, **generate_options) -> AdaptResult:
    """Adapt a mesh of ``domain`` to the field ``f`` in ``iterations`` remeshing steps.

    ``f`` maps (N, 2) points to (N,) values or (N, k) for k fields (their metrics are
    intersected).  ``target``: triangles per adapted mesh (see
    :func:`~anisomesh.metric.from_field`, which gets ``norm``, ``h_min``, ``h_max`` and
    ``max_ratio``; its count assumes ``generate``'s default gradation).  The start is a mesh
    for ``initial`` (a metric) or, by default, a uniform isotropic one asking for
    ``target / 4`` triangles.  ``progress(fraction, message)`` spans the whole run (each
    ``generate`` call reports into its share); returning False cancels
    (:class:`~anisomesh.errors.Cancelled`, ``.mesh`` the last finished mesh).  ``error``:
    an optional indicator ``error(mesh) -> float`` recorded per step.  Other keyword
    arguments go to :func:`anisomesh.generate` (``min_angle``, ``gradation``, ``max_sites``).
    """
    from .engine import generate
    from .metric import from_field
    from .verify import verify

    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) or iterations < 0:
        raise OptionError(f"iterations must be an integer >= 0, got {iterations!r}", "iterations", iterations)
    if isinstance(target, bool) or not isinstance(target, (int, float, np.integer, np.floating)) \
            or not (math.isfinite(target) and target > 0):
        raise OptionError(f"target must be a finite number of triangles > 0, got {target!r}", "target", target)
    if progress is not None and not callable(progress):
        raise OptionError(f"progress must be None or a callable (fraction, message), got {progress!r}",
                          "progress", progress)
    min_angle = generate_options.get("min_angle", MIN_ANGLE)
    steps = int(iterations) + 1
    result = AdaptResult(mesh=None, metric=None)
    for step in range(steps):
        t0 = time.perf_counter()

        def report(fraction: float, message: str, step=step) -> Optional[bool]:
            if progress is None:
                return None
            return progress((step + fraction) / steps, f"adapt step {step}/{steps - 1}: {message}")

        if step and report(0.0, "recovering the metric") is False:
            raise Cancelled("adaptation cancelled by the caller", mesh=result.mesh)
        attempts = 1 if not step and initial is not None else RETRIES + 1  # a given start is kept
        for attempt in range(attempts):
            goal = target * (1.0 - RETRY_SHRINK * attempt)
            if step:
                prev = result.mesh
                metric = from_field(prev.points, prev.triangles, _sample(f, prev.points), target=goal,
                                    norm=norm, h_min=h_min, h_max=h_max, max_ratio=max_ratio)
            else:
                metric = initial if initial is not None else _uniform(domain, INITIAL_SHARE * goal)
            try:
                mesh = generate(domain, metric, progress=report if progress is not None else None,
                                **generate_options)
            except Cancelled as exc:
                raise Cancelled("adaptation cancelled by the caller", mesh=exc.mesh or result.mesh) from exc
            check = verify(mesh, domain, mesh.metric, min_angle=min_angle)
            if check.ok:
                break
            if attempt == attempts - 1:
                raise VerificationError(f"adapt step {step}: the mesh failed verification "
                                        f"({attempt + 1} attempts): {'; '.join(map(str, check.failures))}",
                                        mesh=mesh, report=check)
        result.metric = metric
        result.mesh = mesh
        entry = {"step": step, "triangles": int(mesh.n_triangles), "nodes": int(len(mesh.points)),
                 "seconds": time.perf_counter() - t0, "retries": attempt}
        if error is not None:
            entry["error"] = float(error(mesh))
        result.history.append(entry)
    return result
