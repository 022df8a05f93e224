"""Mesh settings of a sketch mesh and the metric they define.

One :class:`MeshSettings` is shared by the document object (its properties), the scripted
:func:`anisomesh.freecad.mesh_sketch` and the task panel, so that the three build the same
metric.  Lengths are in the sketch's units (FreeCAD: mm); ``angle`` is in degrees, as FreeCAD
shows angles, while ``angle_expr`` follows :func:`anisomesh.metric.from_expressions` (radians).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List

from .. import metric as am
from ..errors import MetricError

#: Size modes of the base metric.
SIZE_MODES = ("Constant", "Expressions")


@dataclass
class MeshSettings:
    """What to mesh with.

    size_mode: ``"Constant"`` (``h1``, ``h2``, ``angle``) or ``"Expressions"`` (``h1_expr``,
        ``h2_expr``, ``angle_expr`` in ``x``, ``y``: sketch coordinates).
    h1, h2: sizes along the direction at ``angle`` (degrees, CCW from the sketch x axis) and
        across it.
    bl_geometry: sketch geometry indices of the curves a boundary layer grows from (empty: no
        layer); ``bl_normal`` is the first layer's thickness, ``bl_growth`` the layer growth
        factor, ``bl_tangent`` the size along the curves (and the size the layer grows to).
    min_angle: degrees, measured in the metric; gradation: metric gradation bound (``0`` = off);
    order: 1 (tria3) or 2 (tria6, mid-side nodes on the exact curves); max_sites: site budget.
    """

    size_mode: str = "Constant"
    h1: float = 10.0
    h2: float = 10.0
    angle: float = 0.0
    h1_expr: str = "10"
    h2_expr: str = "10"
    angle_expr: str = "0"
    bl_geometry: List[int] = field(default_factory=list)
    bl_normal: float = 1.0
    bl_growth: float = 1.2
    bl_tangent: float = 5.0
    min_angle: float = 20.0
    gradation: float = 1.5
    order: int = 2
    max_sites: int = 200000

    def __post_init__(self) -> None:
        if self.size_mode not in SIZE_MODES:
            raise MetricError(f"size mode must be one of {SIZE_MODES}, not {self.size_mode!r}")
        if self.order not in (1, 2):
            raise ValueError(f"element order must be 1 or 2, not {self.order!r}")
        self.bl_geometry = [int(g) for g in self.bl_geometry]

    def base_metric(self):
        """The metric without the boundary layer."""
        if self.size_mode == "Constant":
            return am.constant(self.h1, self.h2, math.radians(self.angle))
        return am.from_expressions(self.h1_expr, self.h2_expr, self.angle_expr)

    def metric(self, sketch_geometry):
        """The full metric for a :class:`~anisomesh.freecad.sketch.SketchGeometry`."""
        base = self.base_metric()
        if not self.bl_geometry:
            return base
        curves = [sketch_geometry.curve_of_geometry(g) for g in self.bl_geometry]
        return am.intersect(base, am.boundary_layer(curves, self.bl_normal, self.bl_tangent, self.bl_growth))

    @property
    def gradation_arg(self):
        """``gradation`` as ``anisomesh.generate`` takes it (None switches grading off)."""
        return None if not self.gradation else float(self.gradation)
