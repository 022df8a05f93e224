"""The ``fem`` subcommand of ``python3 -m bench``: sets up FreeCAD, runs, writes the report."""
from __future__ import annotations

import argparse
import shutil
import sys

from .meshers import SETTINGS
from .problems import names


def command_line(a: argparse.Namespace) -> str:
    """The command that reproduces this run (for the report's header)."""
    parts = ["/usr/bin/python3 -m bench fem", f"--out {a.out}"]
    parts += [f"--problems {a.problems}"] if a.problems else []
    parts += [f"--settings {a.settings}"] if a.settings else []
    return " ".join(parts)


def main(a: argparse.Namespace) -> int:
    """Run the bench (or only rewrite its report) with the parsed ``fem`` arguments."""
    from anisomesh.freecad import locate

    locate.ensure_freecad()
    from .report import write_report
    from .run import MAX_NODES, load_all, run_bench

    if a.report_only:
        data = load_all(a.out)
    else:
        ccx = a.ccx or shutil.which("ccx")
        if not ccx:
            print("bench fem: no CalculiX (ccx) on PATH; install calculix-ccx or pass --ccx", file=sys.stderr)
            return 2
        settings = a.settings.split(",") if a.settings else list(SETTINGS)
        unknown = [s for s in settings if s not in SETTINGS]
        if unknown:
            print(f"bench fem: unknown settings {unknown}; known: {', '.join(SETTINGS)}", file=sys.stderr)
            return 2
        data = run_bench(a.out, names(a.problems.split(",") if a.problems else ()), settings, ccx,
                         redo_reference=a.redo_reference, max_nodes=a.max_nodes or MAX_NODES,
                         log=lambda m: print(m, flush=True))
    print(write_report(data, a.out, command_line(a)))
    return 0
