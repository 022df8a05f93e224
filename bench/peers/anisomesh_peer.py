"""anisomesh itself, called the way a user calls it: the raw metric, ``gradation=GRADATION``.

``anisomesh.generate`` grades the metric itself (the peers get the graded metric ready-made),
so its timed call includes the gradation.  The mesh's curve nodes lie exactly on the curves.
"""
from __future__ import annotations

import time
from typing import Dict, Tuple

import numpy as np

from ..cases import GRADATION


def run_anisomesh(prob, metric, raw_metric=None, domain=None,
                  expected: float = 0.0) -> Tuple[np.ndarray, np.ndarray, Dict]:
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
