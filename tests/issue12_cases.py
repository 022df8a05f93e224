"""Reliability cases of issue 12 (items 1-3): extreme anisotropy, a rotating field, fields
whose finest size is tiny against the bounding box.

Each case is a function returning ``(domain, metric)``.  Run one case, in its own process
with a memory cap, and print the measurements::

    python3 tests/issue12_cases.py CASE [CASE ...]      # or "all" (one process per case
                                                        # keeps the peak RSS per case)

prints, per case: triangles, expected count, their ratio, seconds, peak RSS (MB) and whether
``anisomesh.verify`` passed.  ``tests/test_issue12.py`` runs the fast ones in the suite.
"""
from __future__ import annotations

import math
import os
import resource
import sys
import time
from typing import Callable, Dict, Tuple

import numpy as np

# run as a script, the worktree's package, not an installed one
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from anisomesh import metric as am  # noqa: E402
from anisomesh.geometry import CircularArc, Domain, Segment  # noqa: E402


def polygon(points) -> list:
    """Closed chain of segments through ``points``."""
    pts = [np.asarray(p, dtype=float) for p in points]
    return [Segment(pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts))]


def holes_and_curves(ratio: float = 795.0, h_long: float = 2.8, angle: float = 0.35):
    """A 2 x 1 rectangle with two circular holes, two internal segments and an isolated
    point, under a constant metric ``h_long : h_long / ratio`` at ``angle``."""
    outer = polygon([(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)])
    holes = [CircularArc((0.5, 0.5), 0.2, 0.0, 2 * math.pi), CircularArc((1.4, 0.55), 0.15, 0.0, 2 * math.pi)]
    inner = [Segment((0.9, 0.2), (1.1, 0.8)), Segment((1.7, 0.1), (1.85, 0.9))]
    domain = Domain(outer + holes + inner, points=[(0.25, 0.85)])
    return domain, am.constant(h_long, h_long / ratio, angle)


def ngon(ratio: float = 682.0, n: int = 30, h_long: float = 2.2, angle: float = 0.2):
    """A regular ``n``-gon of segments (radius 1) under a constant ``ratio``:1 metric."""
    t = 2 * math.pi * np.arange(n) / n
    return Domain(polygon(np.column_stack([np.cos(t), np.sin(t)]))), am.constant(h_long, h_long / ratio, angle)


def rotating(ratio: float = 20.0, h_long: float = 0.1):
    """Unit square under ``M = R(theta) diag(1/h1^2, 1/h2^2) R(theta)^T`` whose direction
    turns by a full turn across the square (theta = pi (x + y))."""
    def sizes(x, y):
        return h_long, h_long / ratio, np.pi * (x + y)
    return Domain(polygon([(0, 0), (1, 0), (1, 1), (0, 1)])), am.from_sizes(sizes, label="rotating")


def vortex(ratio: float = 20.0, h_long: float = 0.1):
    """Unit square under a field aligned with circles about its centre: the direction turns
    once around (0.5, 0.5), where it is undefined."""
    def sizes(x, y):
        return h_long, h_long / ratio, np.arctan2(y - 0.5, x - 0.5) + 0.5 * np.pi
    return Domain(polygon([(0, 0), (1, 0), (1, 1), (0, 1)])), am.from_sizes(sizes, label="vortex")


def sliver_front(thickness: float = 1e-3):
    """A ``1 x thickness`` strip under a tanh front across it at x = 0.5: the size along x
    goes from 0.0003 at the front to 0.0083 away from it; across, the strip's thickness / 4."""
    def sizes(x, y):
        h1 = 0.0003 + 0.008 * np.tanh(np.abs(x - 0.5) / 0.05)
        return h1, thickness / 4, 0.0
    return Domain(polygon([(0, 0), (1, 0), (1, thickness), (0, thickness)])), am.from_sizes(sizes, label="tanh")


def wall_layer(h_normal: float = 1e-6, h_tangent: float = 0.05, growth: float = 1.2):
    """Unit square with a boundary layer on its bottom side and ``h_tangent`` beyond it (the
    field of issue 12's report, made when layers ran on at ``h_tangent`` over the whole domain;
    they now end at their thickness, issue 14)."""
    curves = polygon([(0, 0), (1, 0), (1, 1), (0, 1)])
    layer = am.boundary_layer([curves[0]], h_normal=h_normal, h_tangent=h_tangent, growth=growth)
    return Domain(curves), am.intersect(am.constant(h_tangent, h_tangent), layer)


CASES: Dict[str, Callable[[], Tuple]] = {
    "holes_334": lambda: holes_and_curves(334.0),
    "holes_795": lambda: holes_and_curves(795.0),
    "holes_1000": lambda: holes_and_curves(1000.0),
    "holes_795_fine": lambda: holes_and_curves(795.0, h_long=1.0),
    "holes_334_fine": lambda: holes_and_curves(334.0, h_long=1.0),
    "ngon_682": lambda: ngon(682.0),
    "ngon_1000": lambda: ngon(1000.0),
    "rotating_20": lambda: rotating(20.0, h_long=0.3),
    "rotating_50": lambda: rotating(50.0, h_long=0.5),
    "vortex_20": lambda: vortex(20.0, h_long=0.15),
    "sliver_front": sliver_front,
    "wall_1e-6": lambda: wall_layer(1e-6),
    "wall_1e-7": lambda: wall_layer(1e-7),
}


def run(name: str) -> dict:
    """Mesh case ``name``; returns its measurements (or the error)."""
    import anisomesh
    from anisomesh.verify import verify
    domain, metric = CASES[name]()
    t0 = time.perf_counter()
    out = {"case": name}
    try:
        mesh = anisomesh.generate(domain, metric)
    except Exception as exc:  # reported, not raised: the campaign goes on
        out.update(error=f"{type(exc).__name__}: {str(exc)[:120]}", seconds=time.perf_counter() - t0)
    else:
        out.update(seconds=time.perf_counter() - t0, triangles=mesh.n_triangles,
                   expected=mesh.stats["expected_triangles"])
        out["ratio"] = out["triangles"] / out["expected"]
        t1 = time.perf_counter()
        report = verify(mesh, domain, mesh.metric)
        out.update(verify_s=time.perf_counter() - t1, ok=report.ok)
        if not report.ok:
            out["failed"] = report.checks_failed()
    out["rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


if __name__ == "__main__":
    names = list(CASES) if sys.argv[1:] == ["all"] else sys.argv[1:]
    for case in names:
        print(run(case), flush=True)
