"""Command line of the suite.

``python3 -m bench run --out bench/results [--quick] [--scale] [--cases A,B] [--meshers X,Y]
[--reps N] [--no-pictures] [--timeout S] [--merge] [--keep-meshes]`` runs the suite;
``python3 -m bench accuracy [--out DIR] [--counts 3000,6000,12000] [--functions F,G] [--reps N]``
runs the accuracy study (``bench.accuracy``: the Hessian cases at several counts, ratios to
the best peer); ``python3 -m bench profile CASE [--out FILE] [--lines]`` profiles ``anisomesh.generate`` on one
case with cProfile (top functions by cumulative and own time), or with line_profiler on the
functions cProfile ranks highest (``--lines``);
``/usr/bin/python3 -m bench fem [--out bench/results/fem] [--problems P,Q] [--settings S,T]
[--redo-reference] [--max-nodes N] [--report-only]`` runs the FEM accuracy bench
(``bench.fem``: FreeCAD FEM + CalculiX, nodes needed per peak-stress error) under FreeCAD's Python.
"""
from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python3 -m bench", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run the suite")
    r.add_argument("--out", default="bench/results")
    r.add_argument("--quick", action="store_true", help="small cases, one repetition")
    r.add_argument("--scale", action="store_true", help="add the 1M-triangle case")
    r.add_argument("--cases", help="comma-separated case names (default: the mode's list)")
    r.add_argument("--meshers", help="comma-separated meshers (default: all)")
    r.add_argument("--reps", type=int, help="repetitions per run (default 3, quick 1)")
    r.add_argument("--no-pictures", action="store_true")
    r.add_argument("--timeout", type=float, default=3600.0, help="seconds per worker run")
    r.add_argument("--merge", action="store_true",
                   help="keep earlier results in --out for the runs not redone")
    r.add_argument("--keep-meshes", action="store_true", help="keep the meshes in OUT/runs/*.npz")
    acc = sub.add_parser("accuracy", help="the accuracy study: Hessian cases at several counts")
    acc.add_argument("--out", default="bench/results/accuracy")
    acc.add_argument("--counts", default="3000,6000,12000", help="comma-separated expected counts")
    acc.add_argument("--functions", help="comma-separated functions of bench.interp (default: all)")
    acc.add_argument("--reps", type=int, default=3, help="runs per mesher and case (default 3)")
    acc.add_argument("--meshers", help="comma-separated meshers (default: anisomesh, bamg, mmg2d, "
                                       "anisomesh-adaptive)")
    acc.add_argument("--merge", action="store_true",
                     help="keep earlier results in --out for the runs not redone")
    acc.add_argument("--report-only", action="store_true",
                     help="run nothing: write the tables from --out's results.json")
    p = sub.add_parser("profile", help="profile anisomesh.generate on one case")
    p.add_argument("case")
    p.add_argument("--out", default=None, help="write the profile text here")
    p.add_argument("--lines", action="store_true", help="line_profiler on the top functions")
    p.add_argument("--quick", action="store_true")
    fem = sub.add_parser("fem", help="FEM accuracy per node (FreeCAD FEM + CalculiX; FreeCAD's Python)")
    fem.add_argument("--out", default="bench/results/fem")
    fem.add_argument("--problems", help="comma-separated problems of bench.fem.problems (default: all)")
    fem.add_argument("--settings", help="comma-separated mesher settings of bench.fem.meshers (default: all)")
    fem.add_argument("--ccx", default=None, help="CalculiX executable (default: ccx on PATH)")
    fem.add_argument("--redo-reference", action="store_true", help="solve the references again")
    fem.add_argument("--max-nodes", type=int, default=None, help="largest mesh of a series (default 60000)")
    fem.add_argument("--report-only", action="store_true", help="rewrite fem.md from fem.json")
    a = ap.parse_args(argv)
    if a.cmd == "fem":
        from .fem.cli import main as fem_main

        return fem_main(a)
    if a.cmd == "run":
        from .run import run_suite

        run_suite(a.out, quick=a.quick, scale=a.scale,
                  cases=a.cases.split(",") if a.cases else None,
                  meshers=a.meshers.split(",") if a.meshers else None,
                  reps=a.reps, pictures=not a.no_pictures, timeout=a.timeout,
                  merge=a.merge, keep_meshes=a.keep_meshes)
        return 0
    if a.cmd == "accuracy":
        from .accuracy import run_study

        run_study(a.out, counts=[int(c) for c in a.counts.split(",")],
                  functions=a.functions.split(",") if a.functions else None, reps=a.reps,
                  meshers=a.meshers.split(",") if a.meshers else None, merge=a.merge,
                  report_only=a.report_only)
        return 0
    from .profile import profile_case

    text = profile_case(a.case, quick=a.quick, lines=a.lines)
    if a.out:
        with open(a.out, "w", encoding="utf-8") as fh:
            fh.write(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
