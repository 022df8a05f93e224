"""Shewchuk's Triangle (``pip install triangle``): isotropic quality mesh (20 degrees) at the
metric's smallest size.

The boundary is sampled on the exact curves at that size (Triangle may split boundary segments
further; those Steiner points lie on chords).  The size field is imposed by refinement passes
with per-triangle area constraints (``bench.sizing.refine_to_size``); all passes are timed.
"""
from __future__ import annotations

import time
from typing import Dict, Tuple

import numpy as np

from ..problem import Problem, smallest_size
from ..sizing import refine_to_size


def run_triangle(prob: Problem, metric, raw_metric=None, domain=None) -> Tuple[np.ndarray, np.ndarray, Dict]:
    """Triangle ``-pq20 -a`` (iterated ``-r``) at the smallest size of ``metric``."""
    def h(xy):
        return smallest_size(metric, xy)
    t0 = time.perf_counter()
    verts, segs, _ = prob.pslg(h)
    pslg = {"vertices": verts, "segments": segs}
    if len(prob.holes):
        pslg["holes"] = prob.holes
    out = refine_to_size(pslg, h, min_angle=20.0, slack=1.5)
    t1 = time.perf_counter()
    return out["vertices"], out["triangles"].astype(np.int64), {"mesh_s": t1 - t0, "setup_s": 0.0}
