"""The anisomesh document object: a ``Fem::FemMeshObjectPython`` meshing a sketch.

FEM analyses use it like their own Gmsh and Netgen meshes: ``FemMesh`` holds the mesh,
``Shape`` links the face built from the sketch (:mod:`anisomesh.freecad.face`: the bullseye
face maker, so holes are holes), so FEM constraints on that face's edges find the mesh nodes.
``Shape`` is the link FreeCAD 1.x FEM reads (0.20 reads it too, before its older ``Part``);
documents saved with the former ``Part`` link are migrated when they are opened.  Recompute
meshes the sketch with :func:`anisomesh.freecad.mesh_sketch`; a failed recompute keeps the
previous mesh, writes the reason into ``Status`` and the report view, and marks the object
invalid.  This module's path (``anisomesh.freecad.feature``) and the class name ``AnisoMesh``
are stored in saved documents: never move or rename them.
"""
from __future__ import annotations

from typing import Callable, Optional

import FreeCAD

from ..errors import AnisomeshError
from .face import make_face
from .settings import SIZE_MODES, MeshSettings

#: ``ElementOrder`` values, as FEM's Gmsh object spells them.
ELEMENT_ORDERS = ("1st", "2nd")

#: (property type, name, group, tooltip, MeshSettings field or None) for every property.
PROPERTIES = (
    ("App::PropertyLink", "Sketch", "Mesh", "Sketcher::SketchObject to mesh", None),
    ("App::PropertyLinkGlobal", "Shape", "Mesh", "Face built from the sketch (FEM constraints refer to its edges)", None),
    ("App::PropertyEnumeration", "SizeMode", "Metric", "Constant sizes, or sizes as expressions in x, y", "size_mode"),
    ("App::PropertyLength", "H1", "Metric", "Element size along the direction Angle", "h1"),
    ("App::PropertyLength", "H2", "Metric", "Element size across the direction Angle", "h2"),
    ("App::PropertyAngle", "Angle", "Metric", "Direction of H1, from the sketch x axis", "angle"),
    ("App::PropertyString", "H1Expression", "Metric", "Size along the direction, expression in x, y (sketch mm)", "h1_expr"),
    ("App::PropertyString", "H2Expression", "Metric", "Size across the direction, expression in x, y (sketch mm)", "h2_expr"),
    ("App::PropertyString", "AngleExpression", "Metric", "Direction of H1 in radians, expression in x, y", "angle_expr"),
    ("App::PropertyIntegerList", "BoundaryLayerGeometry", "Boundary layer",
     "Sketch geometry indices (Edge n = index n-1) the boundary layer grows from; empty: none", "bl_geometry"),
    ("App::PropertyLength", "BoundaryLayerNormal", "Boundary layer", "Thickness of the first layer", "bl_normal"),
    ("App::PropertyFloat", "BoundaryLayerGrowth", "Boundary layer", "Growth factor from one layer to the next (>= 1)", "bl_growth"),
    ("App::PropertyLength", "BoundaryLayerTangent", "Boundary layer", "Element size along the layer's curves", "bl_tangent"),
    ("App::PropertyAngle", "MinAngle", "Quality", "Smallest triangle angle, measured in the metric", "min_angle"),
    ("App::PropertyFloat", "Gradation", "Quality", "Metric gradation bound (0 switches grading off)", "gradation"),
    ("App::PropertyInteger", "MaxSites", "Quality", "Site budget: meshing stops with an error beyond it", "max_sites"),
    ("App::PropertyEnumeration", "ElementOrder", "Quality", "1st: tria3; 2nd: tria6 with mid-side nodes on the curves", "order"),
    ("App::PropertyInteger", "NodeCount", "Results", "Nodes of the mesh (read-only)", None),
    ("App::PropertyInteger", "TriangleCount", "Results", "Triangles of the mesh (read-only)", None),
    ("App::PropertyFloat", "MinMetricAngle", "Results", "Smallest angle in degrees, measured in the metric (read-only)", None),
    ("App::PropertyFloat", "MeshingTime", "Results", "Wall time of the last meshing in seconds (read-only)", None),
    ("App::PropertyString", "Status", "Results", "Outcome of the last meshing (read-only)", None),
)
RESULTS = ("NodeCount", "TriangleCount", "MinMetricAngle", "MeshingTime", "Status")


def settings_from(obj) -> MeshSettings:
    """The :class:`MeshSettings` stored in ``obj``'s properties."""
    def val(x):
        return float(x.Value) if hasattr(x, "Value") else x
    kw = {}
    for _, name, _, _, key in PROPERTIES:
        if key is None:
            continue
        v = getattr(obj, name)
        if key == "order":
            v = ELEMENT_ORDERS.index(v) + 1
        elif key == "bl_geometry":
            v = list(v)
        else:
            v = val(v)
        kw[key] = v
    return MeshSettings(**kw)


def apply_settings(obj, settings: MeshSettings) -> None:
    """Write ``settings`` into ``obj``'s properties."""
    for _, name, _, _, key in PROPERTIES:
        if key is None:
            continue
        v = getattr(settings, key)
        if key == "order":
            v = ELEMENT_ORDERS[int(v) - 1]
        setattr(obj, name, v)


class AnisoMesh:
    """Proxy of the ``Fem::FemMeshObjectPython`` anisomesh mesh object."""

    Type = "Fem::FemMeshAnisomesh"

    def __init__(self, obj):
        obj.Proxy = self
        self._add_properties(obj)
        apply_settings(obj, MeshSettings())
        obj.Status = "Not meshed yet"

    @staticmethod
    def _add_properties(obj) -> None:
        for ptype, name, group, tip, _ in PROPERTIES:
            if not hasattr(obj, name):
                obj.addProperty(ptype, name, group, tip)
                if name == "SizeMode":
                    obj.SizeMode = list(SIZE_MODES)
                elif name == "ElementOrder":
                    obj.ElementOrder = list(ELEMENT_ORDERS)
        for name in RESULTS:
            obj.setEditorMode(name, 1)

    def onDocumentRestored(self, obj) -> None:
        obj.Proxy = self
        legacy_face = getattr(obj, "Part", None) if "Part" in obj.PropertiesList else None
        self._add_properties(obj)
        if legacy_face is not None:       # saved before the face link was named Shape
            obj.Shape = legacy_face
            obj.removeProperty("Part")

    def onChanged(self, obj, prop: str) -> None:
        if prop == "Sketch" and obj.Sketch is not None:
            face = getattr(obj, "Shape", None)
            if face is not None and hasattr(face, "Sketch") and face.Sketch != obj.Sketch:
                face.Sketch = obj.Sketch

    def execute(self, obj) -> None:
        run(obj)

    def __getstate__(self):
        return None

    def __setstate__(self, state):
        return None


def run(obj, progress: Optional[Callable[[float, str], Optional[bool]]] = None):
    """Mesh ``obj.Sketch`` with ``obj``'s settings and store the result in ``obj``.

    Returns the :class:`~anisomesh.freecad.api.SketchMesh`.  On failure the previous
    ``FemMesh`` stays, ``Status`` and the report view say why, and the error is re-raised.
    """
    from .api import mesh_sketch

    try:
        if obj.Sketch is None:
            raise AnisomeshError(f"{obj.Label}: no sketch to mesh (set the Sketch property)")
        result = mesh_sketch(obj.Sketch, settings_from(obj), progress=progress)
    except (AnisomeshError, ValueError) as exc:
        obj.Status = f"Failed: {exc}"
        FreeCAD.Console.PrintError(f"{obj.Label}: meshing failed: {exc}\n")
        raise
    obj.FemMesh = result.femmesh
    obj.NodeCount = int(result.femmesh.NodeCount)
    obj.TriangleCount = int(result.mesh.n_triangles)
    obj.MinMetricAngle = float(result.min_metric_angle)
    obj.MeshingTime = float(result.seconds)
    obj.Status = (f"OK: {obj.NodeCount} nodes, {obj.TriangleCount} triangles "
                  f"({'tria6' if result.settings.order == 2 else 'tria3'}), "
                  f"min metric angle {obj.MinMetricAngle:.1f} deg, {obj.MeshingTime:.2f} s")
    FreeCAD.Console.PrintMessage(f"{obj.Label}: {obj.Status}\n")
    return result


def _active_analysis(doc):
    """The GUI's active analysis, else the document's only FEM analysis, else None."""
    if FreeCAD.GuiUp:
        import FemGui
        a = FemGui.getActiveAnalysis()
        if a is not None and a.Document is doc:
            return a
    analyses = [o for o in doc.Objects if o.isDerivedFrom("Fem::FemAnalysis")]
    return analyses[0] if len(analyses) == 1 else None


def make_mesh_object(sketch, name: str = "AnisoMesh", analysis="active",
                     settings: Optional[MeshSettings] = None, **options):
    """Create the anisomesh mesh object of ``sketch`` (not yet recomputed).

    ``analysis``: ``"active"`` joins the GUI's active FEM analysis (headless: the document's
    only analysis) when there is one; an analysis object joins that one; None joins none.
    ``settings``/``options`` as for :func:`anisomesh.freecad.mesh_sketch`.  Also creates the
    linked face object (:mod:`anisomesh.freecad.face`).  Call ``doc.recompute()`` to mesh.
    """
    from dataclasses import replace

    doc = sketch.Document
    obj = doc.addObject("Fem::FemMeshObjectPython", name)
    AnisoMesh(obj)
    obj.Shape = make_face(sketch)
    obj.Sketch = sketch
    base = settings or MeshSettings()
    apply_settings(obj, replace(base, **options) if options else base)
    if FreeCAD.GuiUp:
        from .gui.viewprovider import ViewProviderAnisoMesh
        ViewProviderAnisoMesh(obj.ViewObject)
        if "Faces & Wireframe" in obj.ViewObject.listDisplayModes():
            obj.ViewObject.DisplayMode = "Faces & Wireframe"
        obj.Shape.ViewObject.Visibility = False
    if analysis == "active":
        analysis = _active_analysis(doc)
    if analysis is not None:
        analysis.addObject(obj)
    return obj
