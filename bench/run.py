"""Run the suite: every case with every mesher, each run in its own worker process.

``python3 -m bench run --out bench/results [--quick] [--scale] [--cases A,B] [--meshers X,Y]``

Isotropic peers (Gmsh default, Triangle) run on the reference cases only: at the metric's
smallest size they would need tens of times the expected count on the scale series and on the
Hessian cases.  The parent process measures every mesh the same way (``measure``), draws one
picture per case and mesher, and writes ``results.md`` / ``results.json``.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from typing import Dict, List, Optional

import numpy as np

from .cases import REFERENCE, Case, build, case_list
from .peers import ADAPTIVE, ANISOTROPIC, MESHERS
from .problem import Problem

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def meshers_for(case: str, chosen: List[str]) -> List[str]:
    """Meshers that run on ``case`` (isotropic peers only on the reference cases, adaptive
    ones only on the Hessian cases, which have an analytic function)."""
    if case in REFERENCE:
        return [m for m in chosen if m not in ADAPTIVE]
    return [m for m in chosen if m in ANISOTROPIC or (m in ADAPTIVE and case.startswith("interp_"))]


def run_worker(case: str, mesher: str, reps: int, quick: bool, out_stem: str, timeout: float,
               scale: Optional[float] = None) -> Dict:
    """Run ``bench.worker`` in a fresh interpreter; its JSON result (or the failure)."""
    spec = {"case": case, "mesher": mesher, "reps": reps, "quick": quick, "scale": scale, "out": out_stem}
    with open(out_stem + ".spec.json", "w") as fh:
        json.dump(spec, fh)
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""),
               OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    try:
        proc = subprocess.run([sys.executable, "-m", "bench.worker", out_stem + ".spec.json"], cwd=ROOT,
                              env=env, timeout=timeout, capture_output=True, text=True)
    except subprocess.TimeoutExpired:
        return {"ok": False, "error": f"timed out after {timeout:.0f} s"}
    if not os.path.exists(out_stem + ".json"):
        return {"ok": False, "error": f"worker exited {proc.returncode}: {proc.stderr[-400:]}"}
    with open(out_stem + ".json") as fh:
        return json.load(fh)


def _mesh_of(case: Case, prob: Problem, arrays):
    """The run's mesh and its boundary-node deviations (exact parameters kept when saved)."""
    from anisomesh.mesh import Mesh

    from .quality import exact_deviation, to_mesh

    pts, tri = arrays["points"], arrays["triangles"]
    if "edges" in arrays:
        mesh = Mesh(points=pts, triangles=tri, regions=arrays["regions"], edges=arrays["edges"],
                    edge_curve=arrays["edge_curve"], edge_params=arrays["edge_params"],
                    exempt=arrays["exempt"].astype(bool), curves=list(case.domain.curves))
        return mesh, exact_deviation(mesh)
    return to_mesh(prob, case.domain, pts, tri)


def measure(case: Case, prob: Problem, mesher: str, result: Dict, arrays, picture: Optional[str]) -> Dict:
    """One record: speed from the worker, quality from ``anisomesh.verify`` and ``bench.quality``."""
    from anisomesh.verify import verify  # the function; ``anisomesh.verify`` may be the module

    from anisomesh.quality import triangle_metric_angles

    rec: Dict = {"case": case.name, "mesher": mesher, "ok": bool(result.get("ok")),
                 "expected": case.expected, "meta": case.meta}
    if not rec["ok"]:
        rec["error"] = result.get("error", "?")
        rec["traceback"] = result.get("traceback")
        return rec
    mesh, dev = _mesh_of(case, prob, arrays)
    n = mesh.n_triangles
    t = float(np.median(result["times"]))
    rec.update(triangles=n, points=mesh.n_points, count_ratio=n / case.expected, time_s=t,
               times=result["times"], setup_s=float(np.median(result["setup_times"])),
               tri_per_s=n / t if t > 0 else float("nan"), peak_rss_mb=result["peak_rss_mb"],
               rss_before_mb=result["rss_before_mb"], info=result.get("info", {}),
               deviation_max=float(dev.max()) if dev.size else 0.0,
               deviation_rel=float(dev.max()) / float(case.domain.size) if dev.size else 0.0)
    t0 = time.perf_counter()
    report = verify(mesh, case.domain, case.metric, min_angle=20.0, check_delaunay=False)
    rec["verify_s"] = time.perf_counter() - t0
    rec["verify_ok"] = bool(report.ok)
    rec["verify_failures"] = dict(report.counts)
    f = report.figures
    rec["verify_figures"] = {k: v for k, v in f.items() if isinstance(v, (int, float, str, bool))}
    rec.update(angle_min=f.get("angle_min"), angle_p1=f.get("angle_p1"),
               share_below_20=report.counts.get("quality.angle", 0) / max(n, 1),
               length_mean=f.get("edge_length_mean"), length_p5=f.get("edge_length_p5"),
               length_p95=f.get("edge_length_p95"), length_share_unit=f.get("edge_length_share"),
               tau_max=f.get("tau_max"), exempt=f.get("exempt"))
    if case.name.startswith("interp_"):
        from .interp import median_errors

        rec["interp"] = median_errors(result["interp_reps"])    # every run's, from the worker
        rec["interp_reps"] = result["interp_reps"]
    if picture:
        from .plots import mesh_picture

        angles = triangle_metric_angles(mesh.points, mesh.triangles, case.metric(mesh.points))
        mesh_picture(picture, mesh.points, mesh.triangles, angles, f"{case.name} / {mesher}")
        rec["picture"] = os.path.basename(picture)
    return rec


def run_suite(out: str, quick: bool = False, scale: bool = False, cases: Optional[List[str]] = None,
              meshers: Optional[List[str]] = None, reps: Optional[int] = None,
              pictures: bool = True, timeout: float = 3600.0, merge: bool = False,
              keep_meshes: bool = False, log=print) -> List[Dict]:
    """Run the suite and write the results into ``out``; returns the records.

    ``merge`` keeps the records of an earlier ``results.json`` in ``out`` for the (case,
    mesher) pairs this run does not redo (e.g. rerun only anisomesh after an engine change).
    The workers' meshes (``out/runs/*.npz``) are deleted once measured unless ``keep_meshes``;
    their JSON results stay.
    """
    os.makedirs(out, exist_ok=True)
    work = os.path.join(out, "runs")
    os.makedirs(work, exist_ok=True)
    reps = reps if reps is not None else (1 if quick else 3)
    chosen = meshers or [m for m in MESHERS if m not in ADAPTIVE]
    records = []
    for name in cases or case_list(quick, scale):
        case = build(name, quick=quick)
        prob = Problem.from_domain(case.domain)
        log(f"{name}: expected {case.expected:,.0f} triangles")
        for mesher in meshers_for(name, chosen):
            stem = os.path.join(work, f"{name}__{mesher}")
            r = 1 if name == "scale_1m" else reps
            result = run_worker(name, mesher, r, quick, stem, timeout, case.meta.get("scale"))
            arrays = dict(np.load(stem + ".npz")) if result.get("ok") else None
            pic = os.path.join(out, f"{name}__{mesher}.png") if pictures else None
            try:
                rec = measure(case, prob, mesher, result, arrays, pic)
            except Exception as exc:  # a mesh the measurement cannot read is that mesher's failure
                rec = {"case": name, "mesher": mesher, "ok": False, "expected": case.expected,
                       "error": f"measuring failed: {type(exc).__name__}: {exc}"}
            records.append(rec)
            if not keep_meshes:
                for ext in (".npz", ".spec.json"):
                    if os.path.exists(stem + ext):
                        os.remove(stem + ext)
            if rec["ok"]:
                log(f"  {mesher:13s} {rec['triangles']:>9,d} tri  {rec['time_s']:8.3f} s  "
                    f"{rec['tri_per_s']:>10,.0f} tri/s  min {rec['angle_min']:5.1f}  p1 {rec['angle_p1']:5.1f}  "
                    f"peak {rec['peak_rss_mb']:6.0f} MB")
            else:
                log(f"  {mesher:13s} FAILED {rec.get('error')}")
    from .report import load, machine, write

    argv = ["python3 -m bench run", "--out", out] + (["--quick"] if quick else []) + (["--scale"] if scale else [])
    argv += ([f"--cases {','.join(cases)}"] if cases else []) + ([f"--meshers {','.join(meshers)}"] if meshers else [])
    argv += [f"--reps {reps}"] if reps != (1 if quick else 3) else []
    run_cases = list(dict.fromkeys(r["case"] for r in records))
    meta = {"command": " ".join(argv), "machine": machine(), "reps": reps,
            "when": time.strftime("%Y-%m-%d %H:%M"),
            "interp_cases": [c for c in run_cases if c.startswith("interp_")]}
    if merge and os.path.exists(os.path.join(out, "results.json")):
        old_meta, old = load(out)
        done = {(r["case"], r["mesher"]) for r in records}
        # the suite's order, then cases outside it (the study's interp_<fn>@<count>) as first met
        order = {c: i for i, c in enumerate(case_list(False, True))}
        for r in old + records:
            order.setdefault(r["case"], len(order))
        rank = {m: i for i, m in enumerate(MESHERS)}
        records = sorted([r for r in old if (r["case"], r["mesher"]) not in done] + records,
                         key=lambda r: (order[r["case"]], rank.get(r["mesher"], len(rank))))
        meta["command"] = old_meta.get("command", "") + " ; then " + meta["command"] + " --merge"
    write(records, meta, out)
    return records
