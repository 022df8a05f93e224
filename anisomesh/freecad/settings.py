"""Mesh settings of a sketch mesh and the metric they define.

How the sizes combine: the *base* metric comes from the size mode (Constant: ``h1``, ``h2``,
``angle``; Expressions; Result: the metric derived from a FEM result, which replaces the base
sizes and is bounded by the Result properties ``HMin``/``HMax`` alone).  The *local* sizes --
curvature sizes, every mesh region (the object's own ``RegionGeometry`` and each FEM
``MeshRegion``) and the boundary layer -- are intersected with the base in every mode
(:func:`anisomesh.metric.intersect`): the mesh is nowhere coarser than the base nor than any
local size, and each local size grows back at the gradation bound away from its geometry.

One :class:`MeshSettings` is shared by the document object (its properties), the scripted
:func:`anisomesh.freecad.mesh_sketch` and the task panel, so that the three build the same
metric.  Lengths are in the sketch's units (FreeCAD: mm); ``angle`` is in degrees, as FreeCAD
shows angles, while ``angle_expr`` follows :func:`anisomesh.metric.from_expressions` (radians).
:data:`SETTING_PROPERTIES` names the document object's property of each field, and
:func:`settings_from`/:func:`apply_settings` convert between the two; they only read and set
attributes, so this module imports no FreeCAD.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, List, Optional, Sequence, Tuple

from .. import defaults
from .. import metric as am
from ..errors import MetricError

#: Size modes of the base metric ("Result": the metric derived from a FEM result and stored
#: with the mesh object, :mod:`anisomesh.freecad.result_mode`).
SIZE_MODES = ("Constant", "Expressions", "Result")
#: ``ElementOrder`` values of the document object, as FEM's Gmsh object spells them.
ELEMENT_ORDERS = ("1st", "2nd")

#: (property type, name, group, tooltip, MeshSettings field) of the document object's settings.
SETTING_PROPERTIES = (
    ("App::PropertyEnumeration", "SizeMode", "Metric", "Constant sizes, or sizes as expressions in x, y", "size_mode"),
    ("App::PropertyLength", "H1", "Metric", "Element size along the direction Angle", "h1"),
    ("App::PropertyLength", "H2", "Metric", "Element size across the direction Angle", "h2"),
    ("App::PropertyAngle", "Angle", "Metric", "Direction of H1, from the sketch x axis", "angle"),
    ("App::PropertyString", "H1Expression", "Metric",
     "Size along the direction, expression in x, y (sketch mm)", "h1_expr"),
    ("App::PropertyString", "H2Expression", "Metric",
     "Size across the direction, expression in x, y (sketch mm)", "h2_expr"),
    ("App::PropertyString", "AngleExpression", "Metric",
     "Direction of H1 in radians, expression in x, y", "angle_expr"),
    ("App::PropertyInteger", "CurvatureElementsPerTurn", "Metric",
     "Elements per full turn of curved sketch edges, graded back to the base size (0: off)", "curvature_per_turn"),
    ("App::PropertyIntegerList", "RegionGeometry", "Mesh region",
     "Sketch geometry indices (curves or points) that get the finer size RegionSize; empty: none", "region_geometry"),
    ("App::PropertyLength", "RegionSize", "Mesh region",
     "Element size on the region's geometry, graded back to the base size by the gradation bound", "region_size"),
    ("App::PropertyIntegerList", "BoundaryLayerGeometry", "Boundary layer",
     "Sketch geometry indices (Edge n = index n-1) the boundary layer grows from; empty: none", "bl_geometry"),
    ("App::PropertyLength", "BoundaryLayerNormal", "Boundary layer", "Thickness of the first layer", "bl_normal"),
    ("App::PropertyFloat", "BoundaryLayerGrowth", "Boundary layer",
     "Growth factor from one layer to the next (>= 1)", "bl_growth"),
    ("App::PropertyLength", "BoundaryLayerTangent", "Boundary layer",
     "Element size along the layer's curves", "bl_tangent"),
    ("App::PropertyLength", "BoundaryLayerThickness", "Boundary layer",
     "Thickness of the layer; beyond it the sizes grow to the base size by the gradation bound "
     "(0: where the layers have grown to the size along the curves)", "bl_thickness"),
    ("App::PropertyAngle", "MinAngle", "Quality", "Smallest triangle angle, measured in the metric", "min_angle"),
    ("App::PropertyFloat", "Gradation", "Quality", "Metric gradation bound (0 switches grading off)", "gradation"),
    ("App::PropertyInteger", "MaxSites", "Quality", "Site budget: meshing stops with an error beyond it", "max_sites"),
    ("App::PropertyEnumeration", "ElementOrder", "Quality",
     "1st: tria3; 2nd: tria6 with mid-side nodes on the curves", "order"),
)


@dataclass(frozen=True)
class RegionSpec:
    """One mesh region: the size ``size`` (mm) on sketch geometry ``geometry`` (indices of
    curves or points) and on the sketch-plane ``points``, or over the whole face (``whole_face``),
    graded back by ``growth`` per unit length (None: the mesh's gradation bound,
    :attr:`MeshSettings.local_growth`).  ``label`` names where it came from in error messages
    (a FEM ``MeshRegion`` object's label, or ``RegionGeometry``)."""

    geometry: Tuple[int, ...] = ()
    size: float = 1.0
    growth: Optional[float] = None
    points: Tuple[Tuple[float, float], ...] = ()
    whole_face: bool = False
    label: str = "region"

    def __post_init__(self) -> None:
        object.__setattr__(self, "geometry", tuple(int(g) for g in self.geometry))
        object.__setattr__(self, "points", tuple((float(x), float(y)) for x, y in self.points))
        if not (math.isfinite(float(self.size)) and float(self.size) > 0.0):
            raise MetricError(f"{self.label}: the region's size must be > 0, got {self.size!r}")
        if self.growth is not None and not float(self.growth) > 1.0:
            raise MetricError(f"{self.label}: the region's growth must be > 1, got {self.growth!r}")
        if not (self.geometry or self.points or self.whole_face):
            raise MetricError(f"{self.label}: the region refers to no sketch geometry, point or face")


def region_spec(value: Any) -> RegionSpec:
    """A :class:`RegionSpec` from itself or from ``(geometry, size)`` / ``(geometry, size, growth)``."""
    if isinstance(value, RegionSpec):
        return value
    if isinstance(value, (tuple, list)) and len(value) in (2, 3):
        geometry = (value[0],) if isinstance(value[0], int) else value[0]
        return RegionSpec(tuple(geometry), float(value[1]), None if len(value) == 2 else value[2])
    raise MetricError(f"a mesh region is a RegionSpec or (geometry indices, size[, growth]), not {value!r}")


@dataclass
class MeshSettings:
    """What to mesh with.

    size_mode: ``"Constant"`` (``h1``, ``h2``, ``angle``) or ``"Expressions"`` (``h1_expr``,
        ``h2_expr``, ``angle_expr`` in ``x``, ``y``: sketch coordinates).
    h1, h2: sizes along the direction at ``angle`` (degrees, CCW from the sketch x axis) and
        across it.
    curvature_per_turn: elements per full turn of the curved sketch curves
        (:func:`anisomesh.metric.curvature`; ``0``: off); 12 by default, as FEM's Gmsh mesh
        object sizes curves.
    region_geometry: sketch geometry indices (curves or points) of a mesh region of size
        ``region_size`` (:func:`anisomesh.metric.region`, graded back by ``gradation``): the
        mesh object's own region properties, one region more than ``regions``.
    regions: further mesh regions (:class:`RegionSpec`, or ``(geometry, size[, growth])``),
        each with its own size and growth; the mesh object fills them from the FEM
        ``MeshRegion`` objects in its ``MeshRegionList`` (:mod:`anisomesh.freecad.regions`).
    bl_geometry: sketch geometry indices of the curves a boundary layer grows from (empty: no
        layer); ``bl_normal`` is the first layer's thickness, ``bl_growth`` the layer growth
        factor, ``bl_tangent`` the size along the curves (and the size the layer grows to),
        ``bl_thickness`` the layer's thickness (``0``: where the layers reach ``bl_tangent``);
        beyond the layer the base metric rules, reached by the gradation bound's growth
        (:func:`anisomesh.metric.boundary_layer`).
    min_angle: degrees, measured in the metric; gradation: metric gradation bound (``0`` = off);
    order: 1 (tria3) or 2 (tria6, mid-side nodes on the exact curves); max_sites: site budget.
    The quality defaults are the core's (:mod:`anisomesh.defaults`), so a sketch meshes as
    ``anisomesh.generate`` would mesh it.
    """

    size_mode: str = "Constant"
    h1: float = 10.0
    h2: float = 10.0
    angle: float = 0.0
    h1_expr: str = "10"
    h2_expr: str = "10"
    angle_expr: str = "0"
    curvature_per_turn: int = 12
    region_geometry: List[int] = field(default_factory=list)
    region_size: float = 1.0
    regions: List[RegionSpec] = field(default_factory=list)
    bl_geometry: List[int] = field(default_factory=list)
    bl_normal: float = 1.0
    bl_growth: float = 1.2
    bl_tangent: float = 5.0
    bl_thickness: float = 0.0
    min_angle: float = defaults.MIN_ANGLE
    gradation: float = defaults.DEFAULT_GRADATION
    order: int = 2
    max_sites: int = defaults.MAX_SITES

    def __post_init__(self) -> None:
        if self.size_mode not in SIZE_MODES:
            raise MetricError(f"size mode must be one of {SIZE_MODES}, not {self.size_mode!r}")
        if self.order not in (1, 2):
            raise ValueError(f"element order must be 1 or 2, not {self.order!r}")
        self.bl_geometry = [int(g) for g in self.bl_geometry]
        self.region_geometry = [int(g) for g in self.region_geometry]
        self.regions = [region_spec(r) for r in self.regions]
        if self.curvature_per_turn < 0:
            raise MetricError(f"curvature elements per turn must be >= 0 (0: off), not {self.curvature_per_turn!r}")

    def base_metric(self):
        """The metric without the local sizes (curvature, mesh region, boundary layer)."""
        if self.size_mode == "Constant":
            return am.constant(self.h1, self.h2, math.radians(self.angle))
        if self.size_mode == "Result":
            raise MetricError("size mode 'Result' takes its metric from a FEM result: mesh the "
                              "mesh object (it stores that metric) or pass metric= to mesh_sketch")
        return am.from_expressions(self.h1_expr, self.h2_expr, self.angle_expr)

    def metric(self, sketch_geometry, base: Optional[Any] = None):
        """The full metric for a :class:`~anisomesh.freecad.sketch.SketchGeometry`: the base
        (``base`` when given, e.g. the metric of a FEM result, else :meth:`base_metric`)
        intersected with the local sizes (:meth:`local_metrics`), so that it is nowhere
        coarser than any of them."""
        base = self.base_metric() if base is None else base
        local = self.local_metrics(sketch_geometry)
        return am.intersect(base, *local) if local else base

    def all_regions(self) -> List[RegionSpec]:
        """``region_geometry`` (when set) as a region, then ``regions``."""
        if not self.region_geometry:
            return list(self.regions)
        return [RegionSpec(tuple(self.region_geometry), self.region_size, label="RegionGeometry")] + self.regions

    def local_metrics(self, sketch_geometry) -> list:
        """Curvature sizes, each mesh region and the boundary layer, as far as they are set
        (in every size mode, "Result" included)."""
        out = []
        if self.curvature_per_turn:
            out.append(am.curvature(sketch_geometry.curves, self.curvature_per_turn,
                                    gradation=self.local_growth))
        for spec in self.all_regions():
            out.append(region_metric(sketch_geometry, spec, self.local_growth))
        if self.bl_geometry:
            curves = [sketch_geometry.curve_of_geometry(g) for g in self.bl_geometry]
            out.append(am.boundary_layer(curves, self.bl_normal, self.bl_tangent, self.bl_growth,
                                         thickness=self.bl_thickness or None, gradation=self.local_growth))
        return out

    @property
    def local_growth(self) -> float:
        """Growth factor of the local sizes away from their curves: ``gradation`` when it lets
        sizes grow (> 1), else the core's default (grading off or 1 still needs the local
        sizes to end somewhere)."""
        return float(self.gradation) if self.gradation and self.gradation > 1.0 else defaults.DEFAULT_GRADATION

    @property
    def gradation_arg(self):
        """``gradation`` as ``anisomesh.generate`` takes it (None switches grading off)."""
        return None if not self.gradation else float(self.gradation)


def region_metric(sketch_geometry, spec: RegionSpec, growth: float):
    """The metric of one mesh region: ``spec.size`` over the whole face, or on its curves and
    points graded back by ``spec.growth`` (None: ``growth``) (:func:`anisomesh.metric.region`)."""
    if spec.whole_face:
        return am.constant(spec.size, spec.size, 0.0)
    curves, points = region_sources(sketch_geometry, list(spec.geometry))
    return am.region(curves, spec.size, spec.growth or growth, points=list(points) + list(spec.points))


def region_sources(sketch_geometry, geometry: Sequence[int]):
    """The curves and the ``(k, 2)`` points of the sketch geometry indices ``geometry``
    (SketchError naming an index that is neither a curve nor a point)."""
    points = [sketch_geometry.points[sketch_geometry.point_geo.index(g)]
              for g in geometry if g in sketch_geometry.point_geo]
    curves = [sketch_geometry.curve_of_geometry(g) for g in geometry if g not in sketch_geometry.point_geo]
    return curves, points


def settings_from(obj: Any) -> "MeshSettings":
    """The :class:`MeshSettings` stored in the properties of ``obj`` (the document object)."""
    kw = {}
    for _, name, _, _, key in SETTING_PROPERTIES:
        v = getattr(obj, name)
        if key == "order":
            v = ELEMENT_ORDERS.index(v) + 1
        elif key in ("bl_geometry", "region_geometry"):
            v = list(v)
        elif hasattr(v, "Value"):          # a FreeCAD quantity (length, angle)
            v = float(v.Value)
        kw[key] = v
    return MeshSettings(**kw)


def apply_settings(obj: Any, settings: "MeshSettings") -> None:
    """Write ``settings`` into the properties of ``obj`` (the document object)."""
    for _, name, _, _, key in SETTING_PROPERTIES:
        v = getattr(settings, key)
        if key == "order":
            v = ELEMENT_ORDERS[int(v) - 1]
        setattr(obj, name, v)
