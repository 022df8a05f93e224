"""Profiling of ``anisomesh.generate`` on one benchmark case (for the closing note of issue 4).

The output starts with the seconds by stage (check, grade, count, seeding and initial dual,
refinement: ``mesh.stats``); cProfile then gives where the time goes by function (cumulative
and own time); with ``lines=True``
the anisomesh functions with the largest own time are re-run under line_profiler.
"""
from __future__ import annotations

import cProfile
import io
import pstats


def profile_case(name: str, quick: bool = False, lines: bool = False, top: int = 30) -> str:
    """Profile text of one ``generate`` call on case ``name``."""
    from anisomesh.engine import generate  # imported before profiling: no import time inside

    from .cases import GRADATION, build

    case = build(name, quick=quick)

    def call():
        return generate(case.domain, case.raw_metric, min_angle=20.0, gradation=GRADATION,
                        max_sites=int(max(50_000, 4 * case.expected)))

    prof = cProfile.Profile()
    prof.enable()
    mesh = call()
    prof.disable()
    buf = io.StringIO()
    buf.write(f"case {name}: {mesh.n_triangles} triangles, expected {case.expected:.0f}\n")
    buf.write(stage_table(mesh.stats))
    st = pstats.Stats(prof, stream=buf)
    st.sort_stats("cumulative").print_stats(top)
    st.sort_stats("tottime").print_stats(top)
    if lines:
        buf.write(_line_profile(st, call, top=4))
    return buf.getvalue()


def stage_table(stats: dict) -> str:
    """Seconds by stage of one ``generate`` call (from ``mesh.stats``; under cProfile, so
    slower than a plain run), with each stage's share of the total."""
    from .report import STAGES

    total = float(stats.get("total_s", 0.0)) or 1.0
    rows = [(label, float(stats[key])) for key, label in STAGES if key in stats]
    rows.append(("other (setup, result)", total - sum(t for _, t in rows)))
    lines = [f"  {label:24s} {t:8.3f} s  {100 * t / total:5.1f} %" for label, t in rows]
    return "stages:\n" + "\n".join(lines) + f"\n  {'total':24s} {total:8.3f} s\n"


def _line_profile(st: pstats.Stats, call, top: int) -> str:
    """line_profiler output for the ``top`` anisomesh functions by own time."""
    import sys

    from line_profiler import LineProfiler

    rows = sorted(st.stats.items(), key=lambda kv: kv[1][2], reverse=True)
    lp = LineProfiler()
    added = 0
    for (path, _, fname), _ in rows:
        if "anisomesh" not in path or added >= top:
            continue
        mod = next((m for m in list(sys.modules.values())
                    if getattr(m, "__file__", None) == path), None)
        fn = getattr(mod, fname, None) if mod is not None else None
        if callable(fn):
            lp.add_function(fn)
            added += 1
    lp.runcall(call)
    buf = io.StringIO()
    lp.print_stats(stream=buf)
    return buf.getvalue()
