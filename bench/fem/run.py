"""Run the FEM bench: references first, then every mesher setting's series, into one JSON.

``run_bench(out, problems, settings, ccx)`` solves, per problem, the reference refinement
sequence (FreeCAD's Gmsh with a mesh region on the feature, both sizes shrunk by
:data:`REFERENCE_RATIO` per level: :data:`REFERENCE_LEVELS` levels) and then each setting's
series of :mod:`bench.fem.meshers` from coarse to fine, stopping a series early once it is
converged past the 0.5% target (:func:`series_done`) or the next mesh would pass ``max_nodes``.
Every solve gets a fresh document.  Each problem has its own ``out/<problem>.json``, rewritten
after every mesh and keeping the settings not run this time, so problems can run in parallel
processes and a run can add one setting later (``--settings``); :func:`load_all` joins them.
"""
from __future__ import annotations

import json
import os
import platform
import shutil
import tempfile
import time
from typing import Callable, Dict, List, Optional, Sequence

from .analysis import build_analysis, solve
from .convergence import errors, richardson
from .meshers import SETTINGS, Setting, gmsh_binary, mesh_gmsh
from .problems import Problem, build_sketch, problem

REFERENCE_LEVELS = 5
REFERENCE_RATIO = 2.0 ** 0.5
#: mesh region size of the reference's coarsest level, as a fraction of the feature radius
REFERENCE_SHARE = 0.2
#: a series stops once two meshes in a row are below TARGET: one alone can be a lucky hit
#: (peaks from meshes that do not refine monotonically go up and down by up to 2% here)
TARGET = 0.005
MAX_NODES = 60000
MAX_FAILURES = 2


def reference_sizes(p: Problem, levels: int = REFERENCE_LEVELS) -> List[tuple]:
    """(maximum size, region size) of the reference levels, shrunk by :data:`REFERENCE_RATIO`
    per level (mm)."""
    return [(p.base_size / REFERENCE_RATIO ** k, REFERENCE_SHARE * p.feature_radius / REFERENCE_RATIO ** k)
            for k in range(levels)]


def solve_once(p: Problem, make: Callable, size: tuple, ccx: str, work: str,
               prepare: Optional[Callable] = None) -> Dict:
    """Mesh ``p`` with ``make(doc, sketch, p, size)`` in a new document (then, if given,
    ``prepare(analysis, solver, meshed, size, ccx, folder)``: the adaptive loop), solve in a
    new folder below ``work``, close the document and remove the folder; a record."""
    import FreeCAD

    doc = FreeCAD.newDocument("fem_bench")
    os.makedirs(work, exist_ok=True)
    folder = tempfile.mkdtemp(prefix=f"{p.name}-", dir=work)
    try:
        sketch = build_sketch(doc, p)
        meshed = make(doc, sketch, p, size)
        analysis, solver = build_analysis(doc, meshed.face_obj, meshed.mesh_obj, p)
        if prepare is not None:
            prepare(analysis, solver, meshed, size, ccx, folder)
        s = solve(doc, analysis, solver, meshed.mesh_obj, p, folder, ccx)
        return {"size": list(size), "nodes": s.nodes, "peak": s.peak, "peak_at": list(s.peak_at),
                "mesh_seconds": meshed.seconds, "solve_seconds": meshed.solve_seconds + s.seconds,
                "verified": meshed.verified}
    finally:
        FreeCAD.closeDocument(doc.Name)
        shutil.rmtree(folder, ignore_errors=True)


def series_done(errs: Sequence[float], nodes: Sequence[int], max_nodes: int) -> bool:
    """Whether a series may stop: two meshes in a row below the target, or the next mesh
    (about twice the nodes of the last) would exceed ``max_nodes``."""
    if len(errs) >= 2 and max(errs[-2:]) <= TARGET:
        return True
    return bool(nodes) and 2 * nodes[-1] > max_nodes


def run_reference(p: Problem, ccx: str, work: str, log: Callable) -> Dict:
    """The reference sequence of ``p`` and its :func:`~bench.fem.convergence.richardson` estimate."""
    levels = []
    for size in reference_sizes(p):
        rec = solve_once(p, lambda doc, sk, pr, sz: mesh_gmsh(doc, sk, pr, sz[0], sz[1]), size, ccx, work)
        levels.append(rec)
        log(f"  reference {p.name} max {size[0]:.3g} region {size[1]:.3g}: {rec['nodes']} nodes, "
            f"peak {rec['peak']:.3f} MPa ({rec['solve_seconds']:.0f} s)")
    est = richardson([r["peak"] for r in levels], REFERENCE_RATIO)
    return {"mesher": f"gmsh_region (both sizes / {REFERENCE_RATIO:.4g} per level)", "levels": levels, **est}


def run_series(p: Problem, setting: Setting, reference: float, ccx: str, work: str,
               max_nodes: int, log: Callable, keep: Callable[[List[Dict]], None]) -> List[Dict]:
    """``setting``'s series on ``p`` (coarse to fine, stopping by :func:`series_done`);
    ``keep(records)`` is called after every mesh, so an interrupted run keeps what it measured.

    A size whose mesh or solve fails (say, an anisomesh mesh that fails ``verify``) is
    recorded with the reason and skipped; :data:`MAX_FAILURES` failures in a row end the series.
    """
    records: List[Dict] = []
    for size in setting.sizes(p):
        try:
            rec = solve_once(p, setting.make, size, ccx, work, setting.prepare)
        except Exception as exc:            # recorded in the JSON and the report
            records.append({"size": list(size), "failed": f"{type(exc).__name__}: {exc}"})
            log(f"  {setting.name} {setting.describe(size)}: FAILED {exc}")
            keep(records)
            if all("failed" in r for r in records[-MAX_FAILURES:]) and len(records) >= MAX_FAILURES:
                break
            continue
        rec["error"] = errors([rec["peak"]], reference)[0]
        rec["describe"] = setting.describe(size)
        records.append(rec)
        keep(records)
        log(f"  {setting.name} {rec['describe']}: {rec['nodes']} nodes, peak {rec['peak']:.3f} MPa, "
            f"error {100 * rec['error']:.3f}% (mesh {rec['mesh_seconds']:.1f} s, solve {rec['solve_seconds']:.0f} s)")
        ok = [r for r in records if "error" in r]
        if series_done([r["error"] for r in ok], [r["nodes"] for r in ok], max_nodes):
            break
    return records


def load(path: str) -> Dict:
    """A problem's earlier JSON at ``path``, or an empty one."""
    if os.path.exists(path):
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    return {"meta": {}, "series": {}}


def load_all(out: str) -> Dict:
    """Every problem's JSON in ``out``, in :data:`~bench.fem.problems.PROBLEMS` order, as
    ``{"meta": ..., "problems": {name: entry}}`` (meta: the latest problem run's)."""
    from .problems import PROBLEMS

    data: Dict = {"meta": {}, "problems": {}}
    for name in PROBLEMS:
        path = os.path.join(out, f"{name}.json")
        if os.path.exists(path):
            entry = load(path)
            if entry["meta"].get("when", "") >= data["meta"].get("when", ""):
                data["meta"] = entry["meta"]
            data["problems"][name] = entry
    return data


def save(path: str, data: Dict) -> None:
    with open(path + ".tmp", "w", encoding="utf-8") as fh:
        json.dump(data, fh, indent=1)
    os.replace(path + ".tmp", path)


def versions(ccx: str) -> Dict[str, str]:
    """FreeCAD, gmsh and machine versions for the JSON's metadata."""
    import subprocess

    import FreeCAD

    out = {"freecad": ".".join(FreeCAD.Version()[:3]), "python": platform.python_version(),
           "machine": f"{platform.processor() or platform.machine()} x{os.cpu_count()}", "ccx": ccx}
    try:
        gmsh = gmsh_binary()
        out["gmsh"] = gmsh + " " + subprocess.run([gmsh, "--version"], capture_output=True, text=True,
                                                  timeout=30).stderr.strip()
    except (FileNotFoundError, subprocess.SubprocessError):
        out["gmsh"] = "not installed"
    return out


def run_bench(out: str, problems: Sequence[str], settings: Sequence[str], ccx: str,
              redo_reference: bool = False, max_nodes: int = MAX_NODES,
              log: Callable = print) -> Dict:
    """Run the bench into ``out`` (see the module docstring); returns :func:`load_all`."""
    os.makedirs(out, exist_ok=True)
    meta = versions(ccx)
    work = tempfile.mkdtemp(prefix="anisomesh-fem-bench-")
    try:
        for name in problems:
            p = problem(name)
            path = os.path.join(out, f"{name}.json")
            entry = load(path)
            entry.update({"title": p.title, "notes": p.notes})
            entry["meta"].update(meta, when=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()))
            log(f"{name}: {p.title}")
            if redo_reference or "reference" not in entry:
                entry["reference"] = run_reference(p, ccx, os.path.join(work, "ccx"), log)
                save(path, entry)
            ref = entry["reference"]["reference"]
            log(f"  reference {ref:.3f} MPa (order {entry['reference']['order']}, "
                f"uncertainty {100 * entry['reference']['uncertainty']:.3f}%)")
            for s in settings:
                def keep(records, s=s):
                    entry["series"][s] = records
                    save(path, entry)
                run_series(p, SETTINGS[s], ref, ccx, os.path.join(work, "ccx"), max_nodes, log, keep)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return load_all(out)
