"""Run campaign cases, each in its own capped process, classify them and write the report.

A case runs in a child ``python3 -m campaign child SEED`` under ``RLIMIT_AS`` (6 GiB) and
``RLIMIT_CPU`` (60 CPU seconds), with a wall-clock guard of five times that for a child that
waits without computing, so that a hang, a memory blow-up or a crash in C code is recorded
as that case's outcome instead of stopping the campaign.  Time is judged in CPU seconds (the
child is single-threaded: BLAS threads are pinned to one), so that the campaign's verdicts do
not depend on what else the machine runs; the wall seconds are recorded beside them.  The child prints one JSON line:
what happened (mesh figures, or the exception's class, module and message), timings, peak
RSS and a SHA-256 of the mesh arrays (for the determinism check).  :func:`classify` turns
that into an outcome:

- ``meshed``: a valid case gave a mesh that ``verify`` accepts, with at most 2x the expected
  count (3x when the metric's anisotropy exceeds 100:1), in under 30 CPU seconds of
  ``generate`` and 2 GB, whose ``mesh.metric`` asks nowhere for a size over 1.15x the
  input's (:func:`metric_excess`, at the vertices and the triangles' centroids);
- ``expected_error``: an invalid case raised its expected :mod:`anisomesh.errors` class;
- a failure kind otherwise (all WRONG): ``crash`` (an exception that is not an anisomesh
  error), ``timeout`` (the CPU limit or the wall guard), ``verify_failed``,
  ``accepted_invalid``, ``wrong_error`` (an anisomesh
  error of another class than expected), ``refused_valid`` (an anisomesh error on a valid
  input), ``coarse_metric``, ``over_count``, ``over_time``, ``over_memory``.
"""
from __future__ import annotations

import hashlib
import json
import os
import resource
import signal
import subprocess
import sys
import time
import traceback
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Dict, Iterable, List, Optional

import numpy as np

TIMEOUT_S = 60.0          # CPU seconds a case may use in all (draw, build, mesh, verify)
WALL_GUARD = 5.0          # wall seconds allowed per CPU second before a waiting child is killed
MEMORY_CAP = 6 * 1024 ** 3
TIME_LIMIT_S = 30.0
RSS_LIMIT_MB = 2048.0
COUNT_LIMIT, COUNT_LIMIT_ANISO, ANISO_THRESHOLD = 2.0, 3.0, 100.0
#: largest factor by which a size of ``mesh.metric`` may exceed the input's, in any direction
COARSE_LIMIT = 1.15

FAILURES = ("crash", "timeout", "verify_failed", "accepted_invalid", "wrong_error", "refused_valid",
            "coarse_metric", "over_count", "over_time", "over_memory")

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def mesh_digest(mesh) -> str:
    """SHA-256 of the mesh's points, triangles, regions and curve edges (bit identity)."""
    h = hashlib.sha256()
    for a in (mesh.points, mesh.triangles, mesh.regions, mesh.edges, mesh.edge_params):
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def metric_ratio(metric, points: np.ndarray) -> float:
    """Largest anisotropy ``h_max / h_min`` of ``metric`` over ``points``."""
    from anisomesh.metric import tensor_to_sizes
    h1, h2, _ = tensor_to_sizes(np.asarray(metric(points), dtype=float))
    return float(np.max(h1 / h2))


def metric_width(mesh, expected: float) -> float:
    """Mean width of the domain in metric units, ``2 A / L``: ``A`` its metric area (the
    expected count times the unit triangle's area), ``L`` the metric length of its curves
    (the mesh's curve edges, each in the mean tensor of its ends).  Below about 1 the domain
    is thinner than a unit element, and a conforming mesh needs curve edges about as short
    as the width (a site across it encroaches longer ones), so the count follows ``L`` and
    the width, not the area: the over-counts at extreme anisotropy (README)."""
    P, E = np.asarray(mesh.points, dtype=float), np.asarray(mesh.edges, dtype=np.int64)
    if not len(E):
        return float("inf")
    M = np.asarray(mesh.metric(P), dtype=float)
    d = P[E[:, 1]] - P[E[:, 0]]
    Me = 0.5 * (M[E[:, 0]] + M[E[:, 1]])
    length = float(np.sqrt(np.einsum("ei,eij,ej->e", d, Me, d)).sum())
    return 2.0 * expected * (np.sqrt(3.0) / 4.0) / max(length, 1e-300)


def metric_excess(mesh, metric, options: Dict[str, Any]) -> float:
    """Largest factor by which a size ``mesh.metric`` asks for exceeds the input's in the same
    direction, at the mesh's vertices and its triangles' centroids: the square root of the
    largest eigenvalue of ``mesh.metric^-1 input`` (the input clamped by the case's
    ``h_min``/``h_max`` options, as ``generate`` clamps it).  Above 1 the mesh's metric is
    coarser than the input somewhere."""
    from anisomesh.metric.fields import Clamped
    from anisomesh.metric.tensors import intersect_abc, split
    P, T = np.asarray(mesh.points, dtype=float), np.asarray(mesh.triangles, dtype=np.int64)
    X = np.concatenate([P, P[T].mean(axis=1)])
    if options.get("h_min") is not None or options.get("h_max") is not None:
        metric = Clamped(metric, options.get("h_min"), options.get("h_max"))
    gain = intersect_abc(*split(mesh.metric(X)), *split(np.asarray(metric(X), dtype=float)), return_gain=True)[1]
    return float(np.sqrt(max(float(gain.max()), 0.0)))


def execute(seed: int) -> Dict[str, Any]:
    """Build, mesh and verify case ``seed`` in this process; never raises."""
    from . import cases
    out: Dict[str, Any] = {"seed": int(seed)}
    t0 = time.perf_counter()
    stage = "draw"
    try:
        case = cases.draw(seed)
        out["case"] = case.describe()
        stage = "build"
        import anisomesh
        domain, metric, options = cases.build(case)
        stage = "generate"
        t1, c1 = time.perf_counter(), time.process_time()
        mesh = anisomesh.generate(domain, metric, **options)
        out["mesh_s"] = time.perf_counter() - t1
        # CPU seconds too: on a shared machine the wall clock also counts the others' work
        out["mesh_cpu_s"] = time.process_time() - c1
        out.update(triangles=int(mesh.n_triangles), expected=float(mesh.stats["expected_triangles"]),
                   digest=mesh_digest(mesh), exempt=int(mesh.stats.get("exempt_triangles", 0)))
        out["count_ratio"] = out["triangles"] / max(out["expected"], 1e-300)
        out["metric_ratio"] = metric_ratio(metric, mesh.points)
        out["metric_width"] = metric_width(mesh, out["expected"])
        out["metric_excess"] = metric_excess(mesh, metric, options)
        stage = "verify"
        t2 = time.perf_counter()
        min_angle = float(options.get("min_angle", 20.0))
        report = anisomesh.verify(mesh, domain, mesh.metric, min_angle=min_angle)
        out["verify_s"] = time.perf_counter() - t2
        out["verified"] = bool(report.ok)
        if not report.ok:
            out["verify_failures"] = [str(f)[:200] for f in report.failures][:5]
        out["outcome_raw"] = "mesh"
    except BaseException as exc:  # the campaign records every outcome, MemoryError included
        from anisomesh.errors import AnisomeshError
        out.update(outcome_raw="error", stage=stage, error=type(exc).__name__,
                   error_module=type(exc).__module__, anisomesh_error=isinstance(exc, AnisomeshError),
                   message=str(exc)[:300])
        if not isinstance(exc, AnisomeshError):
            out["traceback"] = traceback.format_exc(limit=6)[-1500:]
    out["total_s"] = time.perf_counter() - t0
    out["rss_mb"] = _peak_rss_mb()
    return out


def _limits(cpu_seconds: float):
    """Child-process caps: address space 6 GiB, ``cpu_seconds`` of CPU (then SIGXCPU ends
    the child), no core files."""
    cpu = max(1, int(np.ceil(cpu_seconds)))

    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))
        resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 5))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    return apply


def run_isolated(seed: int, timeout: float = TIMEOUT_S) -> Dict[str, Any]:
    """Run case ``seed`` in a capped child process (``timeout`` CPU seconds, and five times
    that in wall seconds) and classify it."""
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1",
               PYTHONPATH=_ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-m", "campaign", "child", str(seed)], cwd=_ROOT, env=env,
                              capture_output=True, text=True, timeout=WALL_GUARD * timeout,
                              preexec_fn=_limits(timeout))
    except subprocess.TimeoutExpired:
        raw: Dict[str, Any] = {"seed": int(seed), "outcome_raw": "timeout", "limit": "wall",
                               "total_s": time.perf_counter() - t0}
    else:
        lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
        if lines:
            raw = json.loads(lines[-1])
        elif proc.returncode == -signal.SIGXCPU:
            raw = {"seed": int(seed), "outcome_raw": "timeout", "limit": "cpu", "total_s": time.perf_counter() - t0}
        else:   # died without a word: a signal, or a MemoryError in the interpreter itself
            raw = {"seed": int(seed), "outcome_raw": "error", "error": f"exit {proc.returncode}",
                   "anisomesh_error": False, "message": proc.stderr[-500:], "total_s": time.perf_counter() - t0}
    if "case" not in raw:
        from . import cases
        raw["case"] = cases.draw(seed).describe()
    raw["outcome"] = classify(raw)
    return raw


def classify(r: Dict[str, Any]) -> str:
    """The outcome of a raw child result (see the module docstring)."""
    expect = r["case"]["expect"]
    kind = r["outcome_raw"]
    if kind == "timeout":
        return "timeout"
    if kind == "error":
        if not r.get("anisomesh_error"):
            return "crash"
        if expect is None:
            return "refused_valid"
        import anisomesh.errors as errors
        cls = getattr(errors, r["error"], None)
        return "expected_error" if cls is not None and issubclass(cls, getattr(errors, expect)) else "wrong_error"
    if expect is not None:
        return "accepted_invalid"
    if not r.get("verified"):
        return "verify_failed"
    limit = COUNT_LIMIT_ANISO if max(r.get("metric_ratio", 1.0), r["case"]["ratio"]) > ANISO_THRESHOLD else COUNT_LIMIT
    r["count_limit"] = limit
    breaches = [kind for kind, over in (("coarse_metric", r.get("metric_excess", 1.0) > COARSE_LIMIT),
                                        ("over_count", r["count_ratio"] > limit),
                                        ("over_time", _mesh_seconds(r) > TIME_LIMIT_S),
                                        ("over_memory", r.get("rss_mb", 0.0) > RSS_LIMIT_MB)) if over]
    r["breaches"] = breaches       # every budget exceeded; the outcome is the first
    return breaches[0] if breaches else "meshed"


def _mesh_seconds(r: Dict[str, Any]) -> float:
    """The seconds ``generate`` took: CPU seconds, or wall seconds in records older than
    ``mesh_cpu_s``."""
    return float(r.get("mesh_cpu_s", r.get("mesh_s", 0.0)))


def run_many(seeds: Iterable[int], jobs: int = 2, out_jsonl: Optional[str] = None,
             echo: bool = True, timeout: float = TIMEOUT_S) -> List[Dict[str, Any]]:
    """Run ``seeds`` with ``jobs`` concurrent children (each stopped after ``timeout`` CPU
    seconds); append each result to ``out_jsonl`` as it finishes (a long campaign can be
    watched, and survives an interruption)."""
    seeds = list(seeds)
    results: List[Dict[str, Any]] = []
    fh = open(out_jsonl, "w") if out_jsonl else None
    try:
        with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
            for r in pool.map(lambda seed: run_isolated(seed, timeout), seeds):
                results.append(r)
                if fh:
                    fh.write(json.dumps(r, default=float) + "\n")
                    fh.flush()
                if echo:
                    print(_line(r), flush=True)
    finally:
        if fh:
            fh.close()
    return results


def _line(r: Dict[str, Any]) -> str:
    c = r["case"]
    extra = (f"{r.get('triangles')} tri x{r.get('count_ratio', 0):.2f} {_mesh_seconds(r):.1f}s cpu "
             f"{r.get('rss_mb', 0):.0f}MB" if r["outcome_raw"] == "mesh"
             else f"{r.get('error', r['outcome_raw'])}: {str(r.get('message', ''))[:80]}")
    return f"{r['seed']:6d} {c['category']:15s} {r['outcome']:15s} {extra}"


def check_determinism(results: List[Dict[str, Any]], n: int = 6) -> Dict[str, Any]:
    """Rerun the ``n`` fastest meshed cases (spread over categories) in fresh processes and
    compare their mesh digests: the same case must give a bit-identical mesh."""
    meshed = sorted((r for r in results if r.get("digest")), key=lambda r: r.get("total_s", 0.0))
    picked, cats = [], set()
    for r in meshed:
        if r["case"]["category"] not in cats:
            picked.append(r)
            cats.add(r["case"]["category"])
        if len(picked) == n:
            break
    same = []
    for r in picked:
        again = run_isolated(r["seed"])
        same.append({"seed": r["seed"], "identical": again.get("digest") == r["digest"]})
    return {"checked": len(same), "identical": sum(s["identical"] for s in same), "cases": same}


def table(results: List[Dict[str, Any]], determinism: Optional[Dict[str, Any]] = None) -> str:
    """The Markdown summary: per category, cases, meshed, expected errors, failures by kind,
    worst count ratio, worst size excess of ``mesh.metric`` over the input
    (:func:`metric_excess`), worst meshing time and worst peak RSS (meshed and failed cases)."""
    from .cases import CATEGORIES
    rows = ["| category | cases | meshed | expected errors | failures (kind: n, smallest seed) "
            "| worst count ratio | worst size excess | worst time (CPU s) | worst RSS (MB) |",
            "|---|---:|---:|---:|---|---:|---:|---:|---:|"]

    def row(name: str, rs: List[Dict[str, Any]]) -> str:
        fails: Dict[str, List[int]] = {}
        for r in rs:
            if r["outcome"] in FAILURES:
                fails.setdefault(r["outcome"], []).append(r["seed"])
        ftxt = "; ".join(f"{k}: {len(v)} (seed {min(v)})" for k, v in sorted(fails.items())) or "none"
        also: Dict[str, int] = {}
        for r in rs:          # budgets exceeded besides the one that names the outcome
            for k in r.get("breaches", [])[1:]:
                also[k] = also.get(k, 0) + 1
        if also:
            ftxt += " (of these also " + ", ".join(f"{k}: {n}" for k, n in sorted(also.items())) + ")"
        ratios = [r["count_ratio"] for r in rs if "count_ratio" in r]
        excess = [r["metric_excess"] for r in rs if "metric_excess" in r]
        times = [_mesh_seconds(r) if "mesh_s" in r else r.get("total_s", 0.0) for r in rs]
        rss = [r["rss_mb"] for r in rs if "rss_mb" in r]
        n_ok = sum(r["outcome"] == "meshed" for r in rs)
        n_err = sum(r["outcome"] == "expected_error" for r in rs)
        fmt = lambda v, f: (f % max(v)) if v else "-"   # noqa: E731
        timeouts = any(r["outcome"] == "timeout" for r in rs)
        return (f"| {name} | {len(rs)} | {n_ok} | {n_err} | {ftxt} | {fmt(ratios, '%.2f')} | {fmt(excess, '%.2f')} | "
                f"{'>60 (timeout)' if timeouts else fmt(times, '%.1f')} | {fmt(rss, '%.0f')} |")

    for cat in CATEGORIES:
        rs = [r for r in results if r["case"]["category"] == cat]
        if rs:
            rows.append(row(cat, rs))
    rows.append(row("**all**", results))
    text = "\n".join(rows) + "\n"
    if determinism is not None:
        text += (f"\nDeterminism: {determinism['identical']} of {determinism['checked']} cases rerun in a "
                 f"fresh process gave a bit-identical mesh.\n")
    return text


def smallest_seeds(results: List[Dict[str, Any]]) -> Dict[str, Dict[str, Any]]:
    """For each failure kind, its smallest seed with its category and what happened."""
    out: Dict[str, Dict[str, Any]] = {}
    for r in sorted(results, key=lambda r: r["seed"]):
        k = r["outcome"]
        if k in FAILURES and k not in out:
            out[k] = {"seed": r["seed"], "category": r["case"]["category"], "note": r["case"].get("note", ""),
                      "what": _line(r)}
    return out
