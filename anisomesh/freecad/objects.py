"""Factories of anisomesh's document objects, as FEM's ``ObjectsFem`` makes its own.

The object modules (:mod:`anisomesh.freecad.feature`, :mod:`anisomesh.freecad.face`) hold only
the document objects' proxies, so they load without the GUI (``freecadcmd``, plain Python, a
document opened headless).  The factories here create an object with its proxy and, when the
GUI is up (``FreeCAD.GuiUp``), its view provider; only then do they import GUI modules.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Optional

import FreeCAD

from .face import SketchFace
from .feature import AnisoMesh
from .settings import MeshSettings, apply_settings


def make_face(sketch, name: Optional[str] = None):
    """The face object (:class:`~anisomesh.freecad.face.SketchFace`) of ``sketch``, not yet
    recomputed; in the GUI it gets the plain Part view provider (no Python proxy to store)."""
    obj = sketch.Document.addObject("Part::FeaturePython", name or f"{sketch.Name}_Face")
    SketchFace(obj)
    obj.Sketch = sketch
    if FreeCAD.GuiUp:
        obj.ViewObject.Proxy = 0
    return obj


def _active_analysis(doc):
    """The GUI's active analysis, else the document's only FEM analysis, else None."""
    if FreeCAD.GuiUp:
        import FemGui
        a = FemGui.getActiveAnalysis()
        if a is not None and a.Document is doc:
            return a
    analyses = [o for o in doc.Objects if o.isDerivedFrom("Fem::FemAnalysis")]
    return analyses[0] if len(analyses) == 1 else None


def _attach_view_provider(obj) -> None:
    """The GUI side of a new mesh object: its view provider, shaded with edges; face hidden."""
    from .gui.viewprovider import ViewProviderAnisoMesh
    ViewProviderAnisoMesh(obj.ViewObject)
    if "Faces & Wireframe" in obj.ViewObject.listDisplayModes():
        obj.ViewObject.DisplayMode = "Faces & Wireframe"
    obj.Shape.ViewObject.Visibility = False


def make_mesh_object(sketch, name: str = "AnisoMesh", analysis="active",
                     settings: Optional[MeshSettings] = None, **options):
    """Create the anisomesh mesh object of ``sketch`` (not yet recomputed).

    ``analysis``: ``"active"`` joins the GUI's active FEM analysis (headless: the document's
    only analysis) when there is one; an analysis object joins that one; None joins none.
    ``settings``/``options`` as for :func:`anisomesh.freecad.mesh_sketch`.  Also creates the
    linked face object (:func:`make_face`).  Call ``doc.recompute()`` to mesh.
    """
    doc = sketch.Document
    obj = doc.addObject("Fem::FemMeshObjectPython", name)
    AnisoMesh(obj)
    obj.Shape = make_face(sketch)
    obj.Sketch = sketch
    base = settings or MeshSettings()
    apply_settings(obj, replace(base, **options) if options else base)
    if FreeCAD.GuiUp:
        _attach_view_provider(obj)
    if analysis == "active":
        analysis = _active_analysis(doc)
    if analysis is not None:
        analysis.addObject(obj)
    return obj
