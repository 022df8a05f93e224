"""FreeCAD integration of anisomesh: sketch in, FEM mesh out.

Everything under this package imports FreeCAD (only ``anisomesh.freecad.gui`` imports
FreeCADGui); :mod:`anisomesh.freecad.locate` does not, and puts FreeCAD on ``sys.path`` for
plain Python.  Public entry points (resolved lazily so that ``locate`` can run first):

- :func:`mesh_sketch` (``anisomesh.freecad.api``): mesh a sketch from a script.
- :func:`make_mesh_object` (``anisomesh.freecad.objects``): creates the
  ``Fem::FemMeshObjectPython`` document object (:mod:`anisomesh.freecad.feature`) that FEM
  analyses use like their Gmsh/Netgen meshes.
- :class:`MeshSettings` (``anisomesh.freecad.settings``).
- :func:`adapt_analysis` (``anisomesh.freecad.adapt``): adapt an analysis' mesh to its
  CalculiX solution (size mode "Result", :mod:`anisomesh.freecad.result_mode`).
"""
from __future__ import annotations

__all__ = ["mesh_sketch", "make_mesh_object", "MeshSettings", "SketchError", "adapt_analysis"]


def __getattr__(name):  # PEP 562 lazy re-exports
    if name == "mesh_sketch":
        from .api import mesh_sketch
        return mesh_sketch
    if name == "make_mesh_object":
        from .objects import make_mesh_object
        return make_mesh_object
    if name == "MeshSettings":
        from .settings import MeshSettings
        return MeshSettings
    if name == "adapt_analysis":
        from .adapt import adapt_analysis
        return adapt_analysis
    if name == "SketchError":
        from .sketch import SketchError
        return SketchError
    raise AttributeError(f"module 'anisomesh.freecad' has no attribute {name!r}")
