"""anisomesh itself, called the way a user calls it: the raw metric, ``gradation=GRADATION``.

``anisomesh.generate`` grades the metric itself (the peers get the graded metric ready-made),
so its timed call includes the gradation.  The mesh's curve nodes lie exactly on the curves.
"""
from __future__ import annotations

import time
from typing import Dict, Tuple

import numpy as np

from ..cases import GRADATION


def run_anisomesh(prob, metric, raw_metric=None, domain=None, expected: float = 0.0) -> Tuple[np.ndarray, np.ndarray, Dict]:
    """``anisomesh.generate(domain, raw_metric, min_angle=20, gradation=GRADATION)``."""
    import anisomesh

    t0 = time.perf_counter()
    mesh = anisomesh.generate(domain, raw_metric if raw_metric is not None else metric,
                              min_angle=20.0, gradation=GRADATION,
                              max_sites=int(max(50_000, 4 * expected)))
    t1 = time.perf_counter()
    info = {"mesh_s": t1 - t0, "setup_s": 0.0, "mesh": mesh,
            "stats": {k: v for k, v in dict(mesh.stats).items() if isinstance(v, (int, float, str, bool))}}
    return mesh.points, mesh.triangles, info


#: remeshing steps of the adaptive row (after the uniform start)
ADAPT_ITERATIONS = 3


def _adaptive_run(prob, raw_metric, domain, expected: float, norm: float) -> Tuple[np.ndarray, np.ndarray, Dict]:
    """``anisomesh.adapt`` on the analytic function of a Hessian case (``raw_metric.fn``).

    The exact Hessian is not used: the loop samples the function at the nodes, recovers the
    Hessians and remeshes, ``ADAPT_ITERATIONS`` times from a uniform mesh of a quarter of the
    target, with the L^``norm`` metric of ``metric.from_field``.  Target: the case's
    expected count after gradation, i.e. about the triangle count of the one-shot anisomesh
    mesh, with the case's size clamps (``bench.interp``).  Every step's mesh is verified
    inside ``adapt`` against the metric it was made for.
    """
    import anisomesh

    from ..interp import H_MAX, H_MIN

    fn = getattr(raw_metric, "fn", None)
    if fn is None:
        raise ValueError("the adaptive rows need a case with an analytic function (interp_*)")
    t0 = time.perf_counter()
    result = anisomesh.adapt(domain, fn.value, expected, iterations=ADAPT_ITERATIONS, norm=norm,
                             h_min=H_MIN, h_max=H_MAX, min_angle=20.0, gradation=GRADATION,
                             max_sites=int(max(50_000, 4 * expected)))
    t1 = time.perf_counter()
    mesh = result.mesh
    stats = {k: v for k, v in dict(mesh.stats).items() if isinstance(v, (int, float, str, bool))}
    stats["adapt_history"] = [dict(h) for h in result.history]
    return mesh.points, mesh.triangles, {"mesh_s": t1 - t0, "setup_s": 0.0, "mesh": mesh, "stats": stats}


def run_anisomesh_adaptive(prob, metric, raw_metric=None, domain=None,
                           expected: float = 0.0) -> Tuple[np.ndarray, np.ndarray, Dict]:
    """The adaptive loop with the L2-optimal metric (``norm=2``, from_field's default)."""
    return _adaptive_run(prob, raw_metric, domain, expected, norm=2.0)


def run_anisomesh_adaptive_inf(prob, metric, raw_metric=None, domain=None,
                               expected: float = 0.0) -> Tuple[np.ndarray, np.ndarray, Dict]:
    """The adaptive loop with the L-infinity metric ``D |H|`` (``norm=inf``): the form of the
    one-shot exact-Hessian metric, and the one that balances the H1 seminorm error."""
    return _adaptive_run(prob, raw_metric, domain, expected, norm=float("inf"))
