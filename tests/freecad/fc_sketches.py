"""Sketches the FreeCAD tests mesh, built with real Sketcher geometry."""
from __future__ import annotations

import math

import FreeCAD
import Part
import Sketcher

V = FreeCAD.Vector


def _line(sk, a, b):
    return sk.addGeometry(Part.LineSegment(V(*a, 0) if len(a) == 2 else a, V(*b, 0) if len(b) == 2 else b), False)


def all_types_sketch(doc, name: str = "AllTypes", placement=None):
    """Every sketch geometry type in one valid profile (about 100 x 50 mm).

    Outer loop: rational B-spline, lines, arc of parabola, arc of ellipse, arc of hyperbola.
    Holes: a D made of an arc of circle and a line, a circle, an ellipse, a periodic B-spline.
    Plus an embedded sketch point at (45, 30) and a construction line (ignored).
    Returns ``(sketch, geo)`` with ``geo[kind]`` the geometry index of each kind.
    """
    sk = doc.addObject("Sketcher::SketchObject", name)
    if placement is not None:
        sk.Placement = placement
    geo = {}
    bs = Part.BSplineCurve()
    bs.buildFromPolesMultsKnots([V(0, 0, 0), V(15, -8, 0), V(30, -8, 0), V(45, 0, 0)],
                                [4, 4], [0.0, 1.0], False, 3, [1.0, 2.0, 2.0, 1.0])
    geo["BSplineCurve"] = sk.addGeometry(bs, False)
    _line(sk, (45, 0), (80, 0))
    par = Part.Parabola()
    par.Focal, par.Center, par.XAxis = 5.0, V(100, 20, 0), V(-1, 0, 0)
    arcp = Part.ArcOfParabola(par, -20.0, 20.0)            # (80, 40) -> (80, 0), vertex (100, 20)
    geo["ArcOfParabola"] = sk.addGeometry(arcp, False)
    geo["LineSegment"] = _line(sk, (80, 40), (60, 40))
    arce = Part.ArcOfEllipse(Part.Ellipse(V(40, 40, 0), 20, 8), 0.0, math.pi)  # (60, 40) -> (20, 40)
    geo["ArcOfEllipse"] = sk.addGeometry(arce, False)
    hyp = Part.Hyperbola()
    hyp.MajorRadius, hyp.MinorRadius, hyp.Center, hyp.XAxis = 8.0, 6.0, V(8, 20, 0), V(-1, 0, 0)
    arch = Part.ArcOfHyperbola(hyp, -1.0, 1.0)
    _line(sk, arce.EndPoint, arch.StartPoint)
    geo["ArcOfHyperbola"] = sk.addGeometry(arch, False)
    _line(sk, arch.EndPoint, V(0, 0, 0))
    # holes
    arcc = Part.ArcOfCircle(Part.Circle(V(30, 15, 0), V(0, 0, 1), 5), 0.0, math.pi)
    geo["ArcOfCircle"] = sk.addGeometry(arcc, False)
    _line(sk, (25, 15), (35, 15))
    geo["Circle"] = sk.addGeometry(Part.Circle(V(55, 15, 0), V(0, 0, 1), 4), False)
    geo["Ellipse"] = sk.addGeometry(Part.Ellipse(V(65, 28, 0), 5, 2), False)
    per = Part.BSplineCurve()
    per.buildFromPoles([V(15 + 4 * math.cos(a), 22 + 3 * math.sin(a), 0)
                        for a in [2 * math.pi * k / 6 for k in range(6)]], True, 3)
    geo["PeriodicBSpline"] = sk.addGeometry(per, False)
    geo["Point"] = sk.addGeometry(Part.Point(V(45, 30, 0)), False)
    sk.setConstruction(geo["Point"], False)
    geo["Construction"] = sk.addGeometry(Part.LineSegment(V(-50, -50, 0), V(150, 90, 0)), True)
    doc.recompute()
    return sk, geo


def rectangle_with_hole(doc, name: str = "Plate", W: float = 200.0, L: float = 600.0,
                        d: float = 50.0, placement=None):
    """Plate ``L`` x ``W`` (x along L) with a centred hole of diameter ``d``.

    Geometry indices: 0 bottom, 1 right (x = L), 2 top, 3 left (x = 0), 4 the hole circle.
    """
    sk = doc.addObject("Sketcher::SketchObject", name)
    if placement is not None:
        sk.Placement = placement
    c = [(0, 0), (L, 0), (L, W), (0, W)]
    for i in range(4):
        _line(sk, c[i], c[(i + 1) % 4])
    for i in range(4):
        sk.addConstraint(Sketcher.Constraint("Coincident", i, 2, (i + 1) % 4, 1))
    sk.addGeometry(Part.Circle(V(L / 2, W / 2, 0), V(0, 0, 1), d / 2), False)
    doc.recompute()
    return sk


def lines_arcs_sketch(doc, name: str = "LinesArcs"):
    """Rounded rectangle (lines and arcs of circle) 40 x 20 with a circular hole: curves whose
    numpy equivalents (Segment, CircularArc) exist in anisomesh.geometry."""
    sk = doc.addObject("Sketcher::SketchObject", name)
    r = 4.0
    W, H = 40.0, 20.0
    _line(sk, (r, 0), (W - r, 0))
    sk.addGeometry(Part.ArcOfCircle(Part.Circle(V(W - r, r, 0), V(0, 0, 1), r), -math.pi / 2, 0.0), False)
    _line(sk, (W, r), (W, H - r))
    sk.addGeometry(Part.ArcOfCircle(Part.Circle(V(W - r, H - r, 0), V(0, 0, 1), r), 0.0, math.pi / 2), False)
    _line(sk, (W - r, H), (r, H))
    sk.addGeometry(Part.ArcOfCircle(Part.Circle(V(r, H - r, 0), V(0, 0, 1), r), math.pi / 2, math.pi), False)
    _line(sk, (0, H - r), (0, r))
    sk.addGeometry(Part.ArcOfCircle(Part.Circle(V(r, r, 0), V(0, 0, 1), r), math.pi, 1.5 * math.pi), False)
    sk.addGeometry(Part.Circle(V(25, 10, 0), V(0, 0, 1), 3), False)
    doc.recompute()
    return sk
