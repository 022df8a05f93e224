"""The ``adapt`` command of :mod:`anisomesh.freecad.cli`: adapt an analysis' mesh to its solution.

::

    python3 -m anisomesh.freecad.cli adapt part.FCStd --analysis Analysis --field vonMises \\
        --target-nodes 4000 --iterations 3 -o part.inp

Opens the document, runs :func:`anisomesh.freecad.adapt_analysis` on the analysis (Name or
Label; default: the document's only one), printing each step's phases as they start and the
history table at the end, saves the document (in place or to ``--save``) and writes every
``-o`` file of the final mesh through ``FemMesh.write``; ``--history`` writes the history as
JSON.  Exit status: 0 on success; 2 for bad input (no such analysis, an analysis without one
anisomesh mesh or CalculiX solver, a bad field or setting); 3 when a step failed (meshing,
verification, CalculiX, cancel).  On failure the steps done so far are printed, the message
goes to stderr and the document is not saved.
"""
from __future__ import annotations

import argparse
import json
import os
import sys

from ..metric.solution import PEAK_POWER

#: adapt_analysis keyword -> (option, type, default, help)
_OPTIONS = {
    "field": ("--field", str, "vonMises", "result field or expression (';' between several)"),
    "target_nodes": ("--target-nodes", int, 2000, "nodes asked of each adapted mesh"),
    "iterations": ("--iterations", int, 3, "adaptation steps after the first solve"),
    "norm": ("--norm", float, 2.0, "p of the Lp norm of the interpolation error"),
    "h_min": ("--h-min", float, 0.0, "smallest element size, mm (0: none)"),
    "h_max": ("--h-max", float, 0.0, "largest element size, mm (0: none)"),
    "max_ratio": ("--max-ratio", float, 0.0, "anisotropy cap (0: default)"),
    "peak_weight": ("--peak-weight", float, PEAK_POWER,
                    "goal: weight the error by (|field| / peak)^W, nodes at the peak (0: none)"),
}


def add_parser(sub) -> argparse.ArgumentParser:
    """Add the ``adapt`` sub-command to the ``sub`` parsers of the command line."""
    a = sub.add_parser("adapt", help="adapt the anisomesh mesh of an FEM analysis to its CalculiX solution")
    a.add_argument("document", help=".FCStd file")
    a.add_argument("--analysis", help="FEM analysis Name or Label (default: the only one)")
    for key, (option, typ, default, text) in _OPTIONS.items():
        a.add_argument(option, dest=key, type=typ, default=default, help=f"{text} (default {default})")
    a.add_argument("--work-dir", help="CalculiX working folder (default: FEM's)")
    a.add_argument("--save", help="save the document here instead of in place")
    a.add_argument("-o", "--output", action="append", default=[], help="mesh file to write (repeatable)")
    a.add_argument("--history", help="write the history as JSON here")
    return a


def _find_analysis(doc, name):
    analyses = [o for o in doc.Objects if o.isDerivedFrom("Fem::FemAnalysis")]
    if name is not None:
        analyses = [o for o in analyses if name in (o.Name, o.Label)]
        if not analyses:
            raise ValueError(f"no FEM analysis named {name!r} in {doc.FileName}")
    elif len(analyses) != 1:
        raise ValueError(f"{doc.FileName} holds {len(analyses)} FEM analyses: name one with --analysis")
    return analyses[0]


def _print_phase(fraction: float, message: str) -> None:
    """Progress line per phase of a step (the engine's own meshing reports are left out)."""
    if "meshing: " not in message or "done" in message:
        print(f"[{100 * fraction:5.1f}%] {message}", flush=True)


def run(args) -> int:
    """Run the ``adapt`` command (FreeCAD already importable); returns the exit status."""
    import FreeCAD
    from ..__main__ import EXIT_INPUT, EXIT_OK, EXIT_VERIFY
    from ..errors import AnisomeshError
    from .adapt import AdaptError, adapt_analysis, anisomesh_mesh_of
    from .api import WRITE_SUFFIXES, write_femmesh
    from .compat import load_fem_solver_proxies

    try:
        for path in args.output:
            if not path.lower().endswith(WRITE_SUFFIXES):
                raise ValueError(f"cannot write {path!r}: the suffix must be one of {', '.join(WRITE_SUFFIXES)}")
        load_fem_solver_proxies()
        doc = FreeCAD.openDocument(os.path.abspath(args.document))
        analysis = _find_analysis(doc, args.analysis)
        options = {key: getattr(args, key) for key in _OPTIONS}
        history = adapt_analysis(analysis, work_dir=args.work_dir and os.path.abspath(args.work_dir),
                                 progress=_print_phase, **options)
    except AdaptError as exc:
        if exc.history.steps:
            print(exc.history.table())
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT if isinstance(exc.cause, ValueError) else EXIT_VERIFY
    except (AnisomeshError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    print(history.table())
    for path in args.output:
        write_femmesh(anisomesh_mesh_of(analysis).FemMesh, path)
    if args.save:
        doc.saveAs(os.path.abspath(args.save))
    else:
        doc.save()
    if args.history:
        with open(args.history, "w", encoding="utf-8") as fh:
            json.dump(history.to_dict(), fh, indent=1)
    for path in [doc.FileName] + list(args.output) + ([args.history] if args.history else []):
        print(f"wrote {path}")
    return EXIT_OK
