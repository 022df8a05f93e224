"""Writers of the suite's results: ``results.json`` (every figure) and ``results.md`` (tables).

A record is one (case, mesher) run: see ``bench.run.measure`` for its keys.  The markdown has
three tables: quality and speed per case, the Hessian study (per-node error rates), and the
scale series with the cost per ``n log n`` relative to the smallest run (flat or falling means
no worse than ``n log n``).
"""
from __future__ import annotations

import json
import platform
from typing import Dict, List

import numpy as np


def _f(v, fmt: str) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "-"
    return format(v, fmt)


def with_range(e: Dict, key: str, fmt: str) -> str:
    """``e[key]`` formatted, followed by its ``(min–max)`` over the runs when they differ."""
    def show(v: float) -> str:
        return format(v, fmt).rstrip(".")     # '#' keeps trailing zeros, and a bare point at 1000+

    lo, hi = e.get(key + "_range", (e[key], e[key]))
    text = show(e[key])
    if show(lo) != show(hi):
        text += f" ({show(lo)}–{show(hi)})"
    return text


MAIN_COLS = [
    ("mesher", "mesher", "s"), ("triangles", "triangles", "d"), ("count_ratio", "/expected", ".2f"),
    ("time_s", "time s", ".3f"), ("tri_per_s", "tri/s", ",.0f"), ("angle_min", "min angle", ".1f"),
    ("angle_p1", "p1 angle", ".1f"), ("share_below_20", "<20°", ".2%"), ("length_mean", "len mean", ".2f"),
    ("length_p5", "len p5", ".2f"), ("length_p95", "len p95", ".2f"), ("length_share_unit", "len in [1/√2,√2]", ".0%"),
    ("deviation_rel", "bnd dev / size", ".1e"), ("peak_rss_mb", "peak MB", ".0f"),
]


#: the stages of ``anisomesh.generate`` in its ``mesh.stats`` (seconds), in pipeline order
STAGES = (("check_s", "check metric"), ("grade_s", "grade"), ("count_s", "count"),
          ("initial_s", "seed + initial dual"), ("refine_s", "refine"))


def _stages(record: Dict) -> str:
    """Where a mesher's last run spent its time, by stage (for meshers that report stages)."""
    stats = (record.get("info") or {}).get("stats") or {}
    parts = [f"{label} {stats[key]:.3f}" for key, label in STAGES if key in stats]
    if not parts or not record.get("ok"):
        return ""
    how = {True: " (gradation sweeps compiled by numba)", False: " (gradation sweeps in numpy)"}
    return (f"{record['mesher']} stages of the last run (s): " + ", ".join(parts)
            + how.get(stats.get("grade_compiled"), "") + "\n")


def markdown(records: List[Dict], meta: Dict) -> str:
    """The results as markdown tables (cases in run order)."""
    out = [f"Run: `{meta['command']}` on {meta['machine']}, {meta['when']}; time = median of "
           f"{meta['reps']} run(s) of the meshing call; angles and lengths measured in the graded "
           "metric at the vertices (``anisomesh.verify``); `<20°` = share of triangles with a "
           "metric angle below 20°; bnd dev = largest distance of a boundary node from the exact curve.", ""]
    cases = list(dict.fromkeys(r["case"] for r in records))
    for case in cases:
        rows = [r for r in records if r["case"] == case]
        exp = rows[0].get("expected")
        out.append(f"**{case}** (expected count {_f(exp, ',.0f')})")
        out.append("")
        out.append("| " + " | ".join(c[1] for c in MAIN_COLS) + " |")
        out.append("|" + "|".join("---" for _ in MAIN_COLS) + "|")
        for r in rows:
            if not r.get("ok"):
                out.append(f"| {r['mesher']} | failed: {r.get('error', '?')[:120]} |" + " |" * (len(MAIN_COLS) - 2))
                continue
            out.append("| " + " | ".join(_f(r.get(k), f) for k, _, f in MAIN_COLS) + " |")
        out.append("")
        out += [stages for stages in map(_stages, rows) if stages]
    interp = [r for r in records if r.get("interp") and r.get("ok")]
    if interp:
        out += ["**Accuracy per node** (P1 interpolation of analytic functions, metric from the exact "
                "Hessian at a fixed expected count; smaller is better; each error figure and the nodes "
                "are their own medians over the runs, with the range where the runs' meshes differ; "
                "the min angle is the last run's)", "",
                "| case | mesher | nodes | L2 | H1 | L2·N | H1·√N | min angle |", "|---|---|---|---|---|---|---|---|"]
        for r in interp:
            e = r["interp"]
            out.append(f"| {r['case']} | {r['mesher']} | {e['nodes']} | {e['L2']:.3e} | {e['H1']:.3e} | "
                       f"{with_range(e, 'L2xN', '#.4g')} | {with_range(e, 'H1xsqrtN', '#.4g')} | "
                       f"{_f(r.get('angle_min'), '.1f')} |")
        out.append("")
    scale = [r for r in records if r["case"].startswith("scale_") and r.get("ok")]
    if scale:
        out += ["**Scale series** (`shock` with sizes divided; cost per n log n relative to the "
                "mesher's smallest run)", "",
                "| mesher | case | triangles | time s | tri/s | cost/(n log n) | peak MB |",
                "|---|---|---|---|---|---|---|"]
        for mesher in dict.fromkeys(r["mesher"] for r in scale):
            rows = sorted((r for r in scale if r["mesher"] == mesher), key=lambda r: r["triangles"])
            base = rows[0]["time_s"] / (rows[0]["triangles"] * np.log(rows[0]["triangles"]))
            for r in rows:
                rel = r["time_s"] / (r["triangles"] * np.log(r["triangles"])) / base
                out.append(f"| {mesher} | {r['case']} | {r['triangles']} | {r['time_s']:.2f} | "
                           f"{r['tri_per_s']:,.0f} | {rel:.2f} | {_f(r.get('peak_rss_mb'), '.0f')} |")
        out.append("")
    return "\n".join(out)


def write(records: List[Dict], meta: Dict, out_dir: str) -> None:
    """Write ``results.json`` and ``results.md`` into ``out_dir``."""
    with open(f"{out_dir}/results.json", "w", encoding="utf-8") as fh:
        json.dump({"meta": meta, "records": records}, fh, indent=1, default=_json_default)
    with open(f"{out_dir}/results.md", "w", encoding="utf-8") as fh:
        fh.write(markdown(records, meta) + "\n")


def load(out_dir: str):
    """``(meta, records)`` of an earlier ``results.json`` in ``out_dir``."""
    with open(f"{out_dir}/results.json", encoding="utf-8") as fh:
        data = json.load(fh)
    return data["meta"], data["records"]


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def machine() -> str:
    """A short description of the machine (CPU model, cores, Python)."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            names = [ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")]
        cpu = f"{names[0]} x{len(names)}" if names else cpu
    except OSError:
        pass
    try:
        from importlib.metadata import version
        numba = f"numba {version('numba')}"
    except Exception:   # not installed (importlib.metadata.PackageNotFoundError)
        numba = "no numba"
    return f"{cpu}, Python {platform.python_version()}, {numba}"
