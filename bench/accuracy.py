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

The adaptive rows (``anisomesh.adapt``: 3 remeshing steps from a uniform mesh, Hessians
recovered from the function's nodal values, no exact Hessian; ``metric.from_field`` for the
same triangle count as the one-shot mesh) come in two norms: "adaptive L2" (mesher
``anisomesh-adaptive``, ``norm=2``, the L2-optimal metric) and "adaptive L∞"
(``anisomesh-adaptive-inf``, ``norm=inf``, ``D |H|``: the one-shot metric's form, which
balances the H1 seminorm error).  They run once per case (deterministic, like anisomesh);
their ratios are to the same better peer and to the one-shot exact-Hessian anisomesh row.

``python3 -m bench accuracy --out bench/results/accuracy [--counts 3000,6000,12000]
[--functions atan_front,...] [--reps 3] [--meshers anisomesh-adaptive --merge] [--report-only]`` writes the suite's ``results.md``/``results.json``
for those runs and ``accuracy.md``/``accuracy.json`` with the ratios.
"""
from __future__ import annotations

import json
import os
import time
from typing import Dict, List, Optional, Sequence

import numpy as np

from .interp import FUNCTIONS
from .peers import ADAPTIVE, ANISOTROPIC

COUNTS = (3000, 6000, 12000)
FIGURES = (("L2xN", "L2·N"), ("H1xsqrtN", "H1·√N"))
#: the peers every anisomesh row is compared with
PEERS = tuple(m for m in ANISOTROPIC if m != "anisomesh")
#: the adaptive rows' names in the tables
ADAPTIVE_LABELS = {"anisomesh-adaptive": "adaptive L2", "anisomesh-adaptive-inf": "adaptive L∞"}


def geometric_mean(values: Sequence[float]) -> float:
    """exp(mean(log(values))): the mean of ratios that treats 0.9 and 1/0.9 alike."""
    return float(np.exp(np.mean(np.log(np.asarray(values, dtype=float)))))


def ratios(records: List[Dict]) -> List[Dict]:
    """Per (function, count): every mesher's median figures, anisomesh's ratio to the best
    peer (``<figure>_ratio``) and, per adaptive mesher that ran, ``adaptive[mesher]`` with
    its ratios to the best peer (``<figure>_ratio``) and to one-shot anisomesh
    (``<figure>_vs_oneshot``)."""
    rows = []
    cases = list(dict.fromkeys(r["case"] for r in records))
    for case in cases:
        got = {r["mesher"]: r["interp"] for r in records if r["case"] == case and r.get("ok") and r.get("interp")}
        if "anisomesh" not in got or not any(m in got for m in PEERS):
            continue             # listed by :func:`skipped`
        function, _, count = case[len("interp_"):].partition("@")
        row = {"case": case, "function": function, "count": int(count), "figures": got,
               "adaptive": {m: {} for m in ADAPTIVE if m in got}}
        for key, _ in FIGURES:
            best = min((e[key], m) for m, e in got.items() if m in PEERS)
            row[key + "_best_peer"] = best[1]
            row[key + "_ratio"] = got["anisomesh"][key] / best[0]
            for m, mine in row["adaptive"].items():
                mine[key + "_ratio"] = got[m][key] / best[0]
                mine[key + "_vs_oneshot"] = got[m][key] / got["anisomesh"][key]
        rows.append(row)
    return rows


def skipped(records: List[Dict], rows: List[Dict]) -> List[str]:
    """Cases of ``records`` without a ratio (anisomesh or every peer failed there)."""
    done = {r["case"] for r in rows}
    return [c for c in dict.fromkeys(r["case"] for r in records) if c not in done]


def markdown(rows: List[Dict], meta: Dict) -> str:
    """The study as markdown: per-count tables of L2·N and H1·√N, then the geometric means."""
    from .report import with_range

    peers = [m for m in PEERS if any(m in r["figures"] for r in rows)]
    adaptive = [m for m in ADAPTIVE if any(m in r["figures"] for r in rows)]
    names = ["anisomesh"] + adaptive + peers
    labels = ["anisomesh"] + [ADAPTIVE_LABELS[m] for m in adaptive] + peers
    extra = [(m, suffix, f"{ADAPTIVE_LABELS[m]} {what}") for m in adaptive
             for suffix, what in (("_ratio", "ratio"), ("_vs_oneshot", "/ one-shot"))]
    out = [f"Run: `{meta['command']}` on {meta['machine']}, {meta['when']}; each figure is its own median "
           f"over {meta['reps']} run(s) (range where the runs' meshes differ); ratio = anisomesh / the "
           "better peer (below 1: anisomesh needs fewer nodes for the same error).", ""]
    if adaptive:
        out += ["Adaptive rows: `anisomesh.adapt`, 3 remeshing steps from a uniform mesh, Hessians "
                "recovered from nodal values (no exact Hessian), `from_field` with norm 2 (L2) or inf "
                "(L∞) for the one-shot mesh's expected count; one run each (deterministic). "
                "Their ratio is to the better peer, \"/ one-shot\" to the one-shot exact-Hessian "
                "anisomesh row. \"-\": not run, or failed (see results.md).", ""]
    for key, label in FIGURES:
        out += [f"**{label}**", "",
                "| function | count | " + " | ".join(labels) + " | ratio |" + "".join(f" {e[2]} |" for e in extra),
                "|---|---|" + "---|" * (len(labels) + 1 + len(extra))]
        for r in rows:
            cells = [with_range(r["figures"][m], key, "#.4g") if m in r["figures"] else "-" for m in names]
            more = [f"{r['adaptive'][m][key + suffix]:.3f}" if m in r.get("adaptive", {}) else "-"
                    for m, suffix, _ in extra]
            out.append(f"| {r['function']} | {r['count']} | " + " | ".join(cells)
                       + f" | {r[key + '_ratio']:.3f} |" + "".join(f" {c} |" for c in more))
        out.append("")
    if meta.get("skipped"):
        out += [f"Not compared (anisomesh or both peers failed): {', '.join(meta['skipped'])}.", ""]
    columns = [(None, "_ratio", "anisomesh")] + [(m, suffix, what) for m, suffix, what in extra]
    heads = [f"{label} {what}" for _, _, what in columns for _, label in FIGURES]
    out += ["**Geometric means of the ratios**", "", "| function | " + " | ".join(heads) + " |",
            "|---|" + "---|" * len(heads)]
    for function in list(dict.fromkeys(r["function"] for r in rows)) + ["all"]:
        mine = [r for r in rows if function in ("all", r["function"])]
        cells = []
        for m, suffix, _ in columns:
            for key, _ in FIGURES:
                vals = [r[key + suffix] if m is None else r["adaptive"][m][key + suffix]
                        for r in mine if m is None or m in r.get("adaptive", {})]
                cells.append(f"{geometric_mean(vals):.3f}" if vals else "-")
        out.append(f"| {function} | " + " | ".join(cells) + " |")
    out.append("")
    return "\n".join(out)


def run_study(out: str, counts: Sequence[int] = COUNTS, functions: Optional[Sequence[str]] = None,
              reps: int = 3, meshers: Optional[Sequence[str]] = None, merge: bool = False,
              report_only: bool = False, log=print) -> List[Dict]:
    """Run the study into ``out``; returns its rows (see :func:`ratios`).

    ``meshers`` (default: the anisotropic ones and the adaptive rows) and ``merge`` (keep the
    earlier runs in ``out`` of the meshers not redone) as in ``bench run``.  Adaptive meshers
    run once per case.  ``report_only`` runs nothing and writes the tables from the
    ``results.json`` already in ``out``.
    """
    from .report import load, machine
    from .run import run_suite

    functions = list(functions or FUNCTIONS)
    meshers = list(meshers or (list(ANISOTROPIC) + list(ADAPTIVE)))
    cases = [f"interp_{f}@{int(c)}" for f in functions for c in counts]
    records: List[Dict] = []
    if report_only:
        records = [r for r in load(out)[1] if r["case"] in cases]
    one_shot = [m for m in meshers if m not in ADAPTIVE and not report_only]
    if one_shot:
        records = run_suite(out, cases=cases, meshers=one_shot, reps=reps, pictures=False, merge=merge, log=log)
    adaptive = [m for m in meshers if m in ADAPTIVE and not report_only]
    if adaptive:
        records = run_suite(out, cases=cases, meshers=adaptive, reps=1, pictures=False,
                            merge=merge or bool(one_shot), log=log)
    rows = ratios(records)
    command = (f"python3 -m bench accuracy --out {out} --counts {','.join(str(int(c)) for c in counts)} "
               f"--functions {','.join(functions)} --reps {reps} --meshers {','.join(meshers)}"
               + (" --merge" if merge else "") + (" --report-only" if report_only else ""))
    meta = {"command": command, "machine": machine(), "when": time.strftime("%Y-%m-%d %H:%M"), "reps": reps,
            "skipped": skipped(records, rows)}
    with open(os.path.join(out, "accuracy.json"), "w", encoding="utf-8") as fh:
        json.dump({"meta": meta, "rows": rows}, fh, indent=1, default=float)
    text = markdown(rows, meta)
    with open(os.path.join(out, "accuracy.md"), "w", encoding="utf-8") as fh:
        fh.write(text)
    log(text)
    return rows
