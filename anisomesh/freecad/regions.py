"""FEM mesh regions of the anisomesh mesh object: FEM's own ``MeshRegion`` objects, read as sizes.

FreeCAD FEM users give a finer size on chosen edges as a mesh region: a ``Fem::FeaturePython``
of proxy type ``Fem::MeshRegion`` with ``References`` (edges, vertices or faces of some shape)
and ``CharacteristicLength``, listed in the mesh object's ``MeshRegionList`` (FEM's
``ObjectsFem.makeMeshRegion(doc, mesh, length)`` appends it there, for its Gmsh mesh and for
ours alike; FreeCAD 0.20 and 1.x).  :func:`fem_regions` turns each into a
:class:`~anisomesh.freecad.settings.RegionSpec`, so every region keeps its own size, graded
back to the base by the gradation bound (:func:`anisomesh.metric.region`).

A reference is found on the sketch by its geometry, wherever it points (the mesh object's face,
the sketch itself, or another shape lying in the sketch plane, as FEM's Gmsh tools look
elements up in the shape to mesh): an edge is the sketch curve it lies on, a vertex its point
in the sketch plane, a face the whole face (when it is the mesh object's face).  Anything else
raises :class:`RegionError` naming the region, the reference and why, so that a recompute
fails with the previous mesh kept.  Suppressed regions (FreeCAD 1.x) are skipped.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Any, List, Optional, Tuple

import FreeCAD
import Part

from ..errors import MetricError
from .settings import MeshSettings, RegionSpec, settings_from
from .sketch import defining_external_geometry

#: proxy type of FEM's mesh region objects
REGION_TYPE = "Fem::MeshRegion"


class RegionError(MetricError):
    """A FEM mesh region of the mesh object cannot be used (names the region and why)."""


def _references(region) -> List[Tuple[Any, str]]:
    """(object, sub-element name) pairs of the region's ``References``."""
    out = []
    for obj, subs in getattr(region, "References", []) or []:
        for sub in ((subs,) if isinstance(subs, str) else subs):
            out.append((obj, str(sub)))
    return out


class _SketchPlane:
    """The sketch's non-construction geometry as Part edges in sketch coordinates, and the map
    from global coordinates into the sketch plane."""

    def __init__(self, sketch):
        self.sketch = sketch
        self.inverse = sketch.getGlobalPlacement().inverse()
        geometry = [(i, g) for i, g in enumerate(sketch.Geometry) if not sketch.getConstruction(i)]
        geometry += defining_external_geometry(sketch)
        self.edges = [(i, g.toShape()) for i, g in geometry if type(g).__name__ != "Point"]
        box = sketch.Shape.BoundBox
        self.tol = 1e-6 * max(box.DiagonalLength, 1.0)

    def local(self, point) -> Optional[Tuple[float, float]]:
        """``point`` (global) in sketch coordinates, or None when it is off the sketch plane."""
        q = self.inverse.multVec(FreeCAD.Vector(point))
        return (q.x, q.y) if abs(q.z) <= self.tol else None

    def curve_of(self, edge) -> Optional[int]:
        """Sketch geometry index of the curve that ``edge`` (global) lies on, or None."""
        t0, t1 = edge.ParameterRange
        samples = [self.local(edge.valueAt(t0 + f * (t1 - t0))) for f in (0.0, 0.25, 0.5, 0.75, 1.0)]
        if any(p is None for p in samples):
            return None
        vertices = [Part.Vertex(FreeCAD.Vector(x, y, 0.0)) for x, y in samples]
        for index, shape in self.edges:
            if all(shape.distToShape(v)[0] <= self.tol for v in vertices):
                return index
        return None


def _is_face_of(face, mesh_face) -> bool:
    """True when ``face`` is the mesh object's face (same area and centre, within rounding)."""
    return (abs(face.Area - mesh_face.Area) <= 1e-9 * mesh_face.Area
            and (face.CenterOfMass - mesh_face.CenterOfMass).Length <= 1e-6 * mesh_face.BoundBox.DiagonalLength)


def region_spec_of(region, obj, plane: _SketchPlane) -> RegionSpec:
    """The :class:`RegionSpec` of one FEM ``MeshRegion`` of the mesh object ``obj``."""
    name = f"mesh region {region.Label!r} of {obj.Label}"
    size = float(getattr(region.CharacteristicLength, "Value", region.CharacteristicLength))
    if not size > 0.0:
        raise RegionError(f"{name}: CharacteristicLength is {size:g} mm; set the element size of the region")
    refs = _references(region)
    if not refs:
        raise RegionError(f"{name}: References is empty; select the edges or vertices to refine")
    geometry, points, whole_face = [], [], False
    for ref_obj, sub in refs:
        where = f"{name}: reference {ref_obj.Label}.{sub}"
        try:
            element = ref_obj.Shape.getElement(sub)
        except (AttributeError, IndexError, Part.OCCError, ValueError) as exc:
            raise RegionError(f"{where} cannot be found ({exc})") from None
        if sub.startswith("Edge"):
            index = plane.curve_of(element)
            if index is None:
                raise RegionError(f"{where} lies on no curve of sketch {plane.sketch.Label!r}")
            geometry.append(index)
        elif sub.startswith("Vertex"):
            point = plane.local(element.Point)
            if point is None:
                raise RegionError(f"{where} is not in the plane of sketch {plane.sketch.Label!r}")
            points.append(point)
        elif sub.startswith("Face") and obj.Shape is not None and _is_face_of(element, obj.Shape.Shape.Faces[0]):
            whole_face = True
        else:
            raise RegionError(f"{where}: only edges, vertices and the mesh's own face can be refined")
    return RegionSpec(tuple(dict.fromkeys(geometry)), size, points=tuple(points), whole_face=whole_face,
                      label=name)


def fem_regions(obj) -> List[RegionSpec]:
    """The regions of the FEM ``MeshRegion`` objects in ``obj.MeshRegionList`` (suppressed ones
    skipped); RegionError naming a region that is not a FEM mesh region or cannot be used."""
    regions = list(getattr(obj, "MeshRegionList", []) or [])
    if not regions:
        return []
    if obj.Sketch is None:
        raise RegionError(f"{obj.Label}: no sketch to find the mesh regions on (set the Sketch property)")
    plane = _SketchPlane(obj.Sketch)
    out = []
    for region in regions:
        if getattr(getattr(region, "Proxy", None), "Type", "") != REGION_TYPE:
            why = ("it lost its Python proxy when the document was opened (FEM's femobjects were not "
                   "importable: put FreeCAD's Mod/Fem on sys.path)" if getattr(region, "Proxy", None) is None
                   else f"it is not a FEM mesh region ({REGION_TYPE})")
            raise RegionError(f"{obj.Label}: MeshRegionList holds {region.Label!r}, but {why}")
        if not getattr(region, "Suppressed", False):
            out.append(region_spec_of(region, obj, plane))
    return out


def object_settings(obj) -> MeshSettings:
    """The :class:`MeshSettings` of the mesh object ``obj``: its properties and its FEM mesh regions."""
    return replace(settings_from(obj), regions=fem_regions(obj))
