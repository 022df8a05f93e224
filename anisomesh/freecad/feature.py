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

Like FEM's object modules it holds no GUI code, so documents open and recompute under
``freecadcmd``; :func:`anisomesh.freecad.objects.make_mesh_object` creates the object and, in
the GUI, its view provider.
"""
from __future__ import annotations

from typing import Callable, Optional

import FreeCAD

from ..errors import AnisomeshError
from .result_mode import RESULT_PROPERTIES, ResultSizing, apply_sizing, metric_of
from .settings import ELEMENT_ORDERS, SETTING_PROPERTIES, SIZE_MODES, MeshSettings, apply_settings

#: (property type, name, group, tooltip) of every property: links, settings, results.
PROPERTIES = (
    ("App::PropertyLink", "Sketch", "Mesh", "Sketcher::SketchObject to mesh"),
    ("App::PropertyLinkGlobal", "Shape", "Mesh", "Face built from the sketch (FEM constraints refer to its edges)"),
) + tuple(row[:4] for row in SETTING_PROPERTIES) + (
    ("App::PropertyLinkList", "MeshRegionList", "Mesh region",
     "FEM mesh regions (ObjectsFem.makeMeshRegion): the edges and vertices each References "
     "get its CharacteristicLength, graded back to the base size"),
) + RESULT_PROPERTIES + (
    ("App::PropertyInteger", "NodeCount", "Results", "Nodes of the mesh (read-only)"),
    ("App::PropertyInteger", "TriangleCount", "Results", "Triangles of the mesh (read-only)"),
    ("App::PropertyFloat", "MinMetricAngle", "Results",
     "Smallest angle in degrees, measured in the graded metric the mesh was made for (read-only)"),
    ("App::PropertyFloat", "MeshingTime", "Results", "Wall time of the last meshing in seconds (read-only)"),
    ("App::PropertyString", "Status", "Results", "Outcome of the last meshing (read-only)"),
)
RESULTS = ("NodeCount", "TriangleCount", "MinMetricAngle", "MeshingTime", "Status")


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
        added_result_properties = not hasattr(obj, "ResultMetric")
        for ptype, name, group, tip in PROPERTIES:
            if not hasattr(obj, name):
                obj.addProperty(ptype, name, group, tip)
                if name == "SizeMode":
                    obj.SizeMode = list(SIZE_MODES)
                elif name == "ElementOrder":
                    obj.ElementOrder = list(ELEMENT_ORDERS)
        if list(obj.getEnumerationsOfProperty("SizeMode")) != list(SIZE_MODES):
            mode = obj.SizeMode                # saved before a size mode was added
            obj.SizeMode = list(SIZE_MODES)
            obj.SizeMode = mode
        if added_result_properties:
            apply_sizing(obj, ResultSizing())
        for name in RESULTS:
            obj.setEditorMode(name, 1)
        obj.setEditorMode("ResultMetric", 2)   # a long JSON string: hidden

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


def sketch_of(obj):
    """``obj.Sketch``; AnisomeshError naming the object when it links none."""
    if obj.Sketch is None:
        raise AnisomeshError(f"{obj.Label}: no sketch to mesh (set the Sketch property)")
    return obj.Sketch


def run(obj, progress: Optional[Callable[[float, str], Optional[bool]]] = None):
    """Mesh ``obj.Sketch`` with ``obj``'s settings (its properties, its FEM mesh regions and,
    in size mode "Result", its stored metric as the base) and store the result in ``obj``.

    Returns the :class:`~anisomesh.freecad.api.SketchMesh`.  On failure the previous
    ``FemMesh`` stays, ``Status`` and the report view say why, and the error is re-raised.
    """
    from .api import mesh_sketch
    from .regions import object_settings

    try:
        result = mesh_sketch(sketch_of(obj), object_settings(obj), progress=progress, metric=metric_of(obj))
    except (AnisomeshError, ValueError) as exc:
        record_failure(obj, exc)
        raise
    record_result(obj, result)
    return result


def record_failure(obj, exc: Exception) -> None:
    """Say in ``Status`` and the report view why meshing ``obj`` failed (the mesh stays)."""
    obj.Status = f"Failed: {exc}"
    FreeCAD.Console.PrintError(f"{obj.Label}: meshing failed: {exc}\n")


def record_result(obj, result) -> None:
    """Store a :class:`~anisomesh.freecad.api.SketchMesh` in ``obj``: ``FemMesh`` and results."""
    obj.FemMesh = result.femmesh
    obj.NodeCount = int(result.femmesh.NodeCount)
    obj.TriangleCount = int(result.mesh.n_triangles)
    obj.MinMetricAngle = float(result.min_metric_angle)
    obj.MeshingTime = float(result.seconds)
    obj.Status = (f"OK: {obj.NodeCount} nodes, {obj.TriangleCount} triangles "
                  f"({'tria6' if result.settings.order == 2 else 'tria3'}), "
                  f"min metric angle {obj.MinMetricAngle:.1f} deg, {obj.MeshingTime:.2f} s")
    FreeCAD.Console.PrintMessage(f"{obj.Label}: {obj.Status}\n")
