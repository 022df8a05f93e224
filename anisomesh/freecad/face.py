"""The face a sketch bounds, as a document object FEM constraints can refer to.

A ``Part::FeaturePython`` whose shape is the bullseye face of the sketch's closed wires
(``Part.Face([outer, hole])`` is wrong in FreeCAD 0.20: it adds the hole's area).  Unlike
``Part::Face`` it never fails a recompute: when the sketch bounds no valid face it keeps the
previous shape and warns, so that the mesh object that depends on it still runs and reports
the sketch error with geometry indices.  Stored in documents as
``anisomesh.freecad.face.SketchFace``: never move or rename.  No GUI code: the factory
:func:`anisomesh.freecad.objects.make_face` creates the object and its view provider.
"""
from __future__ import annotations

from typing import Dict, Sequence

import FreeCAD
import Part


def face_of(sketch) -> "Part.Shape":
    """The face (holes removed) bounded by the closed wires of ``sketch.Shape`` (global coordinates)."""
    wires = [w for w in sketch.Shape.Wires if w.isClosed()]
    if not wires:
        raise ValueError(f"sketch {sketch.Label!r} has no closed wire")
    return Part.makeFace(wires, "Part::FaceMakerBullseye")


def face_edge_names(face: "Part.Shape", points: Dict[int, Sequence[float]], tol: float) -> Dict[int, str]:
    """FEM group name of each sketch geometry ``g``, given a point ``points[g]`` on it (global
    coordinates): ``Edge<i>`` for the face's edge ``i`` (1-based, the name FEM constraints use
    for it) passing within ``tol`` of the point, else ``SketchEdge<g+1>`` (a curve inside the
    face, such as an internal line, that is no edge of it).
    """
    names = {}
    for g, p in points.items():
        vertex = Part.Vertex(FreeCAD.Vector(*[float(c) for c in p]))
        on = [i for i, e in enumerate(face.Edges) if e.distToShape(vertex)[0] <= tol]
        names[g] = f"Edge{on[0] + 1}" if on else f"SketchEdge{g + 1}"
    return names


#: FreeCAD's own exception type (``Base.FreeCADError`` in 0.20; guarded: the name is not
#: in every version's API)
_FREECAD_ERROR = getattr(getattr(FreeCAD, "Base", None), "FreeCADError", RuntimeError)


class SketchFace:
    """Proxy of the face object; its ``Sketch`` property links the source sketch."""

    Type = "Anisomesh::SketchFace"

    def __init__(self, obj):
        obj.Proxy = self
        if not hasattr(obj, "Sketch"):
            obj.addProperty("App::PropertyLink", "Sketch", "Base", "Sketch whose closed wires bound the face")

    def execute(self, obj) -> None:
        if obj.Sketch is None:
            return
        try:
            shape = face_of(obj.Sketch)
            if not shape.isValid() or shape.Area <= 0.0:
                raise ValueError("the face maker made an invalid face")
        except (ValueError, Part.OCCError, _FREECAD_ERROR) as exc:
            FreeCAD.Console.PrintWarning(f"{obj.Label}: no face from sketch {obj.Sketch.Label!r} "
                                         f"({exc}); keeping the previous face\n")
            return
        obj.Shape = shape

    def __getstate__(self):
        return None

    def __setstate__(self, state):
        return None

