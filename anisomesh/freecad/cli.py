"""Command line: mesh a sketch of an ``.FCStd`` document, or the built-in example.

Usage (plain Python finds FreeCAD itself; ``freecadcmd`` works too)::

    python3 -m anisomesh.freecad.cli mesh plate.FCStd --sketch Sketch --h1 5 --h2 5 \\
        --bl-geometry 4 --bl-normal 0.5 --bl-growth 1.2 --bl-tangent 2 -o plate.inp -o plate.unv
    python3 -m anisomesh.freecad.cli example --out out/freecad
    python3 -m anisomesh.freecad.cli adapt part.FCStd --analysis Analysis --field vonMises \\
        --target-nodes 4000 --iterations 3 -o part.inp

``adapt`` (:mod:`anisomesh.freecad.cli_adapt`) adapts the analysis' anisomesh mesh to its
CalculiX solution (:func:`anisomesh.freecad.adapt_analysis`) and prints the history.

``mesh`` meshes the named sketch (Name or Label) through its anisomesh mesh object (created,
and joined to the document's only FEM analysis, when the sketch has none), saves the document
(in place, or to ``--save``), and writes every ``-o`` file through ``FemMesh.write``
(.unv, .inp, .vtk, .vtu, .med, .dat, .z88).  ``example`` builds the example sketch of
:mod:`anisomesh.freecad.example` and writes ``example.FCStd``, ``example.inp``,
``example.unv`` and ``example.png`` into ``--out``.  Exit status, as the core command line's
(:mod:`anisomesh.__main__`): 0 on success; 2 for bad input (no such sketch, a sketch that
cannot be meshed, a bad setting or expression, a budget exceeded before meshing); 3 when
meshing failed (refinement stalled, was cancelled, or ran out of ``--max-sites``).  The message
goes to stderr; the document keeps its previous mesh.
"""
from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace
from typing import List, Optional

from . import cli_adapt
from .locate import ensure_freecad

#: option name -> MeshSettings field
_OPTIONS = {"size_mode": str, "h1": float, "h2": float, "angle": float, "h1_expr": str,
            "h2_expr": str, "angle_expr": str, "bl_normal": float, "bl_growth": float,
            "bl_tangent": float, "min_angle": float, "gradation": float, "order": int,
            "max_sites": int, "bl_thickness": float, "curvature_per_turn": int, "region_size": float}
#: option name -> MeshSettings field of comma-separated sketch geometry indices
_GEOMETRY_OPTIONS = ("bl_geometry", "region_geometry")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python3 -m anisomesh.freecad.cli",
                                description="Anisotropic FEM meshes of FreeCAD sketches")
    sub = p.add_subparsers(dest="command", required=True)
    m = sub.add_parser("mesh", help="mesh a sketch of an .FCStd document")
    m.add_argument("document", help=".FCStd file")
    m.add_argument("--sketch", required=True, help="sketch Name or Label")
    m.add_argument("--save", help="save the document here instead of in place")
    m.add_argument("-o", "--output", action="append", default=[], help="mesh file to write (repeatable)")
    for name, typ in _OPTIONS.items():
        m.add_argument("--" + name.replace("_", "-"), type=typ, dest=name,
                       help=f"MeshSettings.{name}")
    for name in _GEOMETRY_OPTIONS:
        m.add_argument("--" + name.replace("_", "-"), dest=name, help="comma-separated sketch geometry indices")
    e = sub.add_parser("example", help="mesh the built-in example sketch")
    e.add_argument("--out", default="out/freecad", help="output folder")
    cli_adapt.add_parser(sub)
    return p


def _find_sketch(doc, name: str):
    for o in doc.Objects:
        if o.isDerivedFrom("Sketcher::SketchObject") and name in (o.Name, o.Label):
            return o
    raise ValueError(f"no sketch named {name!r} in {doc.FileName}")


def _mesh_object_of(sketch):
    from .objects import make_mesh_object
    for o in sketch.Document.Objects:
        if getattr(getattr(o, "Proxy", None), "Type", "") == "Fem::FemMeshAnisomesh" and o.Sketch == sketch:
            return o
    return make_mesh_object(sketch)


def _mesh(obj, outputs: List[str]):
    """Mesh ``obj`` (already holding its settings), write ``outputs``; returns the SketchMesh."""
    from .api import write_femmesh
    from .feature import run
    obj.Shape.recompute()
    result = run(obj)
    obj.purgeTouched()
    for path in outputs:
        write_femmesh(obj.FemMesh, path)
    return result


def main(argv: Optional[List[str]] = None) -> int:
    args = _parser().parse_args(argv)
    for stream in (sys.stdout, sys.stderr):   # messages may hold non-ASCII under LANG=C
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")
    ensure_freecad()
    if args.command == "adapt":
        return cli_adapt.run(args)
    import FreeCAD
    from ..__main__ import EXIT_INPUT, EXIT_OK, failure_code
    from ..errors import AnisomeshError
    from .settings import apply_settings, settings_from
    try:
        if args.command == "example":
            from .example import EXAMPLE_SETTINGS, example_sketch
            from .picture import save_picture
            os.makedirs(args.out, exist_ok=True)
            doc = FreeCAD.newDocument("AnisomeshExample")
            obj = _mesh_object_of(example_sketch(doc))
            apply_settings(obj, EXAMPLE_SETTINGS)
            base = os.path.join(args.out, "example")
            result = _mesh(obj, [base + ".inp", base + ".unv"])
            doc.recompute()
            doc.saveAs(base + ".FCStd")
            save_picture(result, base + ".png")
            written = [base + s for s in (".FCStd", ".inp", ".unv", ".png")]
        else:
            doc = FreeCAD.openDocument(os.path.abspath(args.document))
            obj = _mesh_object_of(_find_sketch(doc, args.sketch))
            given = {k: getattr(args, k) for k in _OPTIONS if getattr(args, k) is not None}
            for name in _GEOMETRY_OPTIONS:
                if getattr(args, name) is not None:
                    given[name] = [int(t) for t in getattr(args, name).split(",") if t.strip()]
            apply_settings(obj, replace(settings_from(obj), **given))
            _mesh(obj, args.output)
            doc.recompute()
            if args.save:
                doc.saveAs(os.path.abspath(args.save))
            else:
                doc.save()
            written = [doc.FileName] + list(args.output)
    except (AnisomeshError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return failure_code(exc) if isinstance(exc, AnisomeshError) else EXIT_INPUT
    print(f"{obj.Label}: {obj.Status}")
    for path in written:
        print(f"wrote {path}")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
