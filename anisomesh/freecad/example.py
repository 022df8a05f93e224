"""The built-in example sketch: lines, arcs, a B-spline and a hole (a bracket, 120 x 60 mm).

Geometry indices: 0 bottom line, 1 right arc of circle (quarter, convex), 2 top B-spline,
3 left line, 4 the hole circle.  The example settings stretch the elements 3:1 along the
bracket (a boundary layer is shown by the CalculiX plate test instead: far from its curves it is
isotropic at its tangential size, which would hide the stretching here).
"""
from __future__ import annotations

import math

import FreeCAD
import Part
import Sketcher  # noqa: F401  (registers Sketcher::SketchObject)

from .settings import MeshSettings

V = FreeCAD.Vector

#: Settings the example is meshed with.
EXAMPLE_SETTINGS = MeshSettings(h1=9.0, h2=3.0, angle=0.0, min_angle=20.0, order=2)


def example_sketch(doc, name: str = "BracketSketch"):
    """Add the example sketch to ``doc`` (recomputed) and return it."""
    sk = doc.addObject("Sketcher::SketchObject", name)
    r = 30.0
    sk.addGeometry(Part.LineSegment(V(0, 0, 0), V(90, 0, 0)), False)
    sk.addGeometry(Part.ArcOfCircle(Part.Circle(V(90, 30, 0), V(0, 0, 1), r), -math.pi / 2, math.pi / 2), False)
    spline = Part.BSplineCurve()
    spline.buildFromPoles([V(90, 60, 0), V(60, 75, 0), V(30, 45, 0), V(0, 40, 0)])
    sk.addGeometry(spline, False)
    sk.addGeometry(Part.LineSegment(V(0, 40, 0), V(0, 0, 0)), False)
    sk.addGeometry(Part.Circle(V(85, 30, 0), V(0, 0, 1), 12.0), False)
    for a, b in ((0, 1), (1, 2), (2, 3), (3, 0)):
        sk.addConstraint(Sketcher.Constraint("Coincident", a, 2, b, 1))
    doc.recompute()
    return sk
