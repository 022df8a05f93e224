"""The accuracy study: the Hessian cases at several expected counts, anisomesh against the best peer.

One expected count per function (the suite's ``interp_*`` cases) says little at the 1% level:
moving the count a little moves every mesher's error per node by about as much, differently
for each, and BAMG's meshes differ from run to run (its H1 per node by up to 3% on these
cases).  The study therefore meshes every function of
``bench.interp.FUNCTIONS`` at each of ``counts`` with anisomesh and the anisotropic peers
(``reps`` runs each, through the suite's workers: ``bench.run.run_suite``), takes each
mesher's median over its runs, and reports for every (function, count) the ratio of
anisomesh's L2·N and H1·√N to the better peer's, then their geometric means per function
and over all.  A ratio below 1 means fewer nodes for the same error.

``python3 -m bench accuracy --out bench/results/accuracy [--counts 3000,6000,12000]
[--functions atan_front,...] [--reps 3]`` writes the suite's ``results.md``/``results.json``
for those runs and ``accuracy.md``/``accuracy.json`` with the ratios.
"""
from __future__ import annotations

import json
import os
import time
from typing import Dict, List, Optional, Sequence

import numpy as np

from .interp import FUNCTIONS
from .peers import ANISOTROPIC

COUNTS = (3000, 6000, 12000)
FIGURES = (("L2xN", "L2·N"), ("H1xsqrtN", "H1·√N"))


def geometric_mean(values: Sequence[float]) -> float:
    """exp(mean(log(values))): the mean of ratios that treats 0.9 and 1/0.9 alike."""
    return float(np.exp(np.mean(np.log(np.asarray(values, dtype=float)))))


def ratios(records: List[Dict]) -> List[Dict]:
    """Per (function, count): every mesher's median figures and anisomesh's ratio to the best peer."""
    rows = []
    cases = list(dict.fromkeys(r["case"] for r in records))
    for case in cases:
        got = {r["mesher"]: r["interp"] for r in records if r["case"] == case and r.get("ok") and r.get("interp")}
        if "anisomesh" not in got or len(got) < 2:
            continue             # listed by :func:`skipped`
        function, _, count = case[len("interp_"):].partition("@")
        row = {"case": case, "function": function, "count": int(count), "figures": got}
        for key, _ in FIGURES:
            best = min((e[key], m) for m, e in got.items() if m != "anisomesh")
            row[key + "_best_peer"] = best[1]
            row[key + "_ratio"] = got["anisomesh"][key] / best[0]
        rows.append(row)
    return rows


def skipped(records: List[Dict], rows: List[Dict]) -> List[str]:
    """Cases of ``records`` without a ratio (anisomesh or every peer failed there)."""
    done = {r["case"] for r in rows}
    return [c for c in dict.fromkeys(r["case"] for r in records) if c not in done]


def markdown(rows: List[Dict], meta: Dict) -> str:
    """The study as markdown: per-count tables of L2·N and H1·√N, then the geometric means."""
    from .report import with_range

    peers = [m for m in ANISOTROPIC if m != "anisomesh" and any(m in r["figures"] for r in rows)]
    out = [f"Run: `{meta['command']}` on {meta['machine']}, {meta['when']}; each figure is its own median "
           f"over {meta['reps']} run(s) (range where the runs' meshes differ); ratio = anisomesh / the "
           "better peer (below 1: anisomesh needs fewer nodes for the same error).", ""]
    for key, label in FIGURES:
        out += [f"**{label}**", "",
                "| function | count | anisomesh | " + " | ".join(peers) + " | ratio |",
                "|---|---|---|" + "---|" * len(peers) + "---|"]
        for r in rows:
            cells = [with_range(r["figures"][m], key, "#.4g") if m in r["figures"] else "-" for m in ["anisomesh"] + peers]
            out.append(f"| {r['function']} | {r['count']} | " + " | ".join(cells) + f" | {r[key + '_ratio']:.3f} |")
        out.append("")
    if meta.get("skipped"):
        out += [f"Not compared (anisomesh or both peers failed): {', '.join(meta['skipped'])}.", ""]
    out += ["**Geometric means of the ratios**", "", "| function | L2·N | H1·√N |", "|---|---|---|"]
    for function in list(dict.fromkeys(r["function"] for r in rows)) + ["all"]:
        mine = [r for r in rows if function in ("all", r["function"])]
        out.append(f"| {function} | " + " | ".join(
            f"{geometric_mean([r[key + '_ratio'] for r in mine]):.3f}" for key, _ in FIGURES) + " |")
    out.append("")
    return "\n".join(out)


def run_study(out: str, counts: Sequence[int] = COUNTS, functions: Optional[Sequence[str]] = None,
              reps: int = 3, log=print) -> List[Dict]:
    """Run the study into ``out``; returns its rows (see :func:`ratios`)."""
    from .report import machine
    from .run import run_suite

    functions = list(functions or FUNCTIONS)
    cases = [f"interp_{f}@{int(c)}" for f in functions for c in counts]
    records = run_suite(out, cases=cases, meshers=list(ANISOTROPIC), reps=reps, pictures=False, log=log)
    rows = ratios(records)
    meta = {"command": f"python3 -m bench accuracy --out {out} --counts {','.join(str(int(c)) for c in counts)} "
                       f"--functions {','.join(functions)} --reps {reps}",
            "machine": machine(), "when": time.strftime("%Y-%m-%d %H:%M"), "reps": reps,
            "skipped": skipped(records, rows)}
    with open(os.path.join(out, "accuracy.json"), "w", encoding="utf-8") as fh:
        json.dump({"meta": meta, "rows": rows}, fh, indent=1, default=float)
    text = markdown(rows, meta)
    with open(os.path.join(out, "accuracy.md"), "w", encoding="utf-8") as fh:
        fh.write(text)
    log(text)
    return rows
