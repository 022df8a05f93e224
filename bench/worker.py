"""One (case, mesher) run in its own process: ``python3 -m bench.worker SPEC.json``.

The spec holds ``case``, ``mesher``, ``reps``, ``quick``, ``scale`` (scale-series divisor or
null) and ``out`` (a path stem).  The worker
builds the case (not timed), runs the mesher ``reps`` times, and writes ``<out>.npz`` (the
last mesh: points, triangles and, for anisomesh, its curve edges and exemptions) and
``<out>.json`` (times of every repetition, the mesher's own figures, peak memory, and on the
Hessian cases the interpolation errors of every repetition's mesh, computed after the peak
memory is read).  Peak memory
is the process's peak resident set size while the mesher runs, which counts the peers' C/C++
allocations too: after the case is built the kernel's high-water mark is reset
(``/proc/self/clear_refs``), and ``VmHWM`` is read after the last repetition; it includes what
stays resident from before (``rss_before_mb``: interpreter, numpy, the case's metric).  Where
the reset is not available the figure is the whole process's ``getrusage`` maximum.
"""
from __future__ import annotations

import gc
import json
import resource
import sys
import time
import traceback

import numpy as np


def _rss_mb() -> float:
    """Peak resident set size (MB) since the last reset, else since the process started."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _reset_peak() -> float:
    """Reset the peak RSS to the current RSS (Linux >= 4.0); returns the current RSS in MB."""
    gc.collect()
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
    except OSError:
        pass
    return _rss_mb()


def run(spec: dict) -> dict:
    from .cases import build
    from .peers import MESHERS
    from .problem import Problem

    case = build(spec["case"], quick=bool(spec.get("quick")), scale=spec.get("scale"))
    prob = Problem.from_domain(case.domain)
    fn = MESHERS[spec["mesher"]]
    kwargs = {"expected": case.expected} if spec["mesher"].startswith("anisomesh") else {}
    rss0 = _reset_peak()
    times, setups, info = [], [], {}
    interp = case.name.startswith("interp_")
    meshes = []
    for _ in range(int(spec.get("reps", 1))):
        t0 = time.perf_counter()
        pts, tri, info = fn(prob, case.metric, raw_metric=case.raw_metric, domain=case.domain, **kwargs)
        wall = time.perf_counter() - t0
        times.append(float(info.get("mesh_s", wall)))
        setups.append(float(info.get("setup_s", 0.0)))
        if interp:
            meshes.append((np.asarray(pts, dtype=float), np.asarray(tri, dtype=np.int64)))
    peak = _rss_mb()
    arrays = {"points": np.asarray(pts, dtype=float), "triangles": np.asarray(tri, dtype=np.int64)}
    mesh = info.pop("mesh", None)
    if mesh is not None:
        arrays.update(edges=mesh.edges, edge_curve=mesh.edge_curve, edge_params=mesh.edge_params,
                      exempt=mesh.exempt, regions=mesh.regions)
    np.savez(spec["out"] + ".npz", **arrays)
    extra = {k: v for k, v in info.items() if k not in ("mesh_s", "setup_s")}
    out = {"ok": True, "times": times, "setup_times": setups, "rss_before_mb": rss0,
           "peak_rss_mb": peak, "info": extra, "expected": case.expected}
    if interp:   # every repetition's accuracy: BAMG's meshes differ from run to run
        from .interp import interpolation_error

        out["interp_reps"] = [interpolation_error(case.raw_metric.fn, P, T) for P, T in meshes]
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    with open(argv[0]) as fh:
        spec = json.load(fh)
    try:
        result = run(spec)
    except Exception as exc:  # the parent records the failure as this mesher's row
        result = {"ok": False, "error": f"{type(exc).__name__}: {exc}",
                  "traceback": traceback.format_exc(limit=8), "peak_rss_mb": _rss_mb()}
    with open(spec["out"] + ".json", "w") as fh:
        json.dump(result, fh, indent=1, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
