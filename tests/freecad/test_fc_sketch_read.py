"""Reading sketches: every geometry type, construction geometry, points, placement."""
from __future__ import annotations


import numpy as np
import pytest

import FreeCAD

from anisomesh.freecad.curves import CURVE_TYPES
from anisomesh.freecad.sketch import read_sketch

from fc_sketches import all_types_sketch


def test_reads_every_geometry_type(doc):
    sk, geo = all_types_sketch(doc)
    sg = read_sketch(sk)
    kinds = {c.type_name for c in sg.curves}
    assert kinds == set(CURVE_TYPES)
    assert geo["Construction"] not in sg.curve_geo            # construction geometry skipped
    assert sg.point_geo == [geo["Point"]]
    np.testing.assert_allclose(sg.points, [[45.0, 30.0]])
    periodic = sg.curve_of_geometry(geo["PeriodicBSpline"])
    assert periodic.geometry.isPeriodic()
    assert len(sg.curves) == len(sk.Geometry) - 2               # all but the point and construction
    assert "sketch geometry %d (ArcOfParabola)" % geo["ArcOfParabola"] == \
        sg.curve_of_geometry(geo["ArcOfParabola"]).describe()


def test_part_curve_protocol_evaluates_part(doc):
    sk, geo = all_types_sketch(doc)
    sg = read_sketch(sk)
    for c in sg.curves:
        t = np.linspace(c.t0, c.t1, 7)
        p = c.point(t)
        assert p.shape == (7, 2) and c.point(t[3]).shape == (2,)
        for u, q in zip(t, p):
            v = c.geometry.value(float(u))
            assert (v.x, v.y) == (q[0], q[1])                   # exactly Part's value
        # derivative = d point / dt (central differences)
        h = 1e-6 * (c.t1 - c.t0)
        tm = t[1:-1]
        fd = (c.point(tm + h) - c.point(tm - h)) / (2 * h)
        np.testing.assert_allclose(c.derivative(tm), fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())
        # projection back onto the curve
        np.testing.assert_allclose(c.project(p[1:-1]), tm, atol=1e-7 * (c.t1 - c.t0))
        assert np.all(c.distance(p) < 1e-9)


def test_placement_maps_to_global(doc):
    pl = FreeCAD.Placement(FreeCAD.Vector(10, -5, 30), FreeCAD.Rotation(FreeCAD.Vector(1, 1, 0), 35))
    sk, geo = all_types_sketch(doc, placement=pl)
    sg = read_sketch(sk)
    xy = np.array([[0.0, 0.0], [45.0, 30.0], [-3.0, 7.5]])
    g = sg.to_global(xy)
    for (x, y), q in zip(xy, g):
        v = pl.multVec(FreeCAD.Vector(x, y, 0))
        np.testing.assert_allclose(q, [v.x, v.y, v.z], atol=1e-12)
    # and the sketch's own shape (global) holds the mapped curve points
    c = sg.curve_of_geometry(geo["ArcOfEllipse"])
    p = sg.to_global(c.point(np.linspace(c.t0, c.t1, 5)))
    dist = [sk.Shape.distToShape(__import__("Part").Vertex(FreeCAD.Vector(*q)))[0] for q in p]
    assert max(dist) < 1e-9


def test_not_a_sketch_is_refused(doc):
    box = doc.addObject("Part::Box", "Box")
    from anisomesh.freecad.sketch import SketchError
    with pytest.raises(SketchError, match="not a Sketcher::SketchObject"):
        read_sketch(box)


def test_sketch_without_curves_is_refused(doc):
    from anisomesh.freecad.sketch import SketchError
    import Part
    sk = doc.addObject("Sketcher::SketchObject", "OnlyPoint")
    sk.addGeometry(Part.Point(FreeCAD.Vector(1, 2, 0)), False)
    doc.recompute()
    with pytest.raises(SketchError, match="no non-construction curves"):
        read_sketch(sk)


def test_second_derivative_evaluates_part(doc):
    sk, geo = all_types_sketch(doc)
    for c in read_sketch(sk).curves:
        t = np.linspace(c.t0, c.t1, 9)[1:-1]
        h = 1e-5 * (c.t1 - c.t0)
        fd = (c.derivative(t + h) - c.derivative(t - h)) / (2 * h)
        np.testing.assert_allclose(c.second_derivative(t), fd, rtol=1e-4, atol=1e-5 * (np.abs(fd).max() + 1))


def test_external_geometry_counts_only_when_defining(doc):
    """External geometry is a reference, not profile, unless FreeCAD 1.1 marks it *defining*:
    then it closes the profile and is meshed (numbered -3, -4, ... as Sketcher does)."""
    import Part
    from anisomesh.freecad import mesh_sketch
    from anisomesh.freecad.sketch import defining_external_geometry

    V = FreeCAD.Vector
    box = doc.addObject("Part::Box", "Box")
    box.Length, box.Width, box.Height = 40.0, 20.0, 5.0
    doc.recompute()
    left = [f"Edge{i + 1}" for i, e in enumerate(box.Shape.Edges)
            if max(abs(v.X) + abs(v.Z) for v in e.Vertexes) < 1e-9][0]   # (0,0,0)-(0,20,0)
    sk = doc.addObject("Sketcher::SketchObject", "Sketch")
    corners = [V(0, 0, 0), V(40, 0, 0), V(40, 20, 0), V(0, 20, 0)]
    for a, b in zip(corners, corners[1:]):
        sk.addGeometry(Part.LineSegment(a, b), False)
    sk.addExternal("Box", left)
    doc.recompute()
    assert defining_external_geometry(sk) == []          # a plain reference is no profile
    assert len(read_sketch(sk).curves) == 3
    sk.delExternal(0)                                      # the same edge, now as defining:
    try:
        sk.addExternal("Box", left, True)                  # FreeCAD 1.1: defining=True
    except TypeError:
        pytest.skip(f"FreeCAD {'.'.join(FreeCAD.Version()[:2])} cannot mark external geometry "
                    "defining (a FreeCAD 1.1 feature); only the reference case was checked")
    doc.recompute()
    assert [g for g, _ in defining_external_geometry(sk)] == [-3]
    r = mesh_sketch(sk, h1=4.0, h2=4.0)
    assert sorted(c.geo_index for c in r.mesh.curves) == [-3, 0, 1, 2]
    P = r.mesh.points[r.mesh.triangles]
    u, w = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    assert abs(0.5 * np.abs(u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]).sum() - 800.0) < 1e-6 * 800.0


def test_part_bspline_area_is_exact_across_its_knots():
    """A circle as a rational Part B-spline (interior knots): the Domain's area is pi r^2 to
    round-off, because quadrature panels end at the knots the curve reports."""
    import math
    import Part
    import anisomesh
    from anisomesh.freecad.curves import PartCurve

    r, w = 5.0, math.sqrt(0.5)               # four rational quadratic quarter arcs
    corners = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0)]
    spline = Part.BSplineCurve()
    spline.buildFromPolesMultsKnots([FreeCAD.Vector(1 + r * x, 2 + r * y, 0) for x, y in corners],
                                    [3, 2, 2, 2, 3], [0.0, 1.0, 2.0, 3.0, 4.0], False, 2,
                                    [1, w, 1, w, 1, w, 1, w, 1])
    curve = PartCurve(spline, 0)
    assert list(curve.breaks()) == [1.0, 2.0, 3.0]
    assert abs(anisomesh.Domain([curve]).area - math.pi * 25.0) < 1e-11 * math.pi * 25.0


def test_part_lines_and_circular_arcs_give_their_nearest_points_in_closed_form():
    """A Part line, circle and arcs (one on a reversed axis, one across the angle-0 seam) give
    the parameters of their nearest points in closed form, as dense sampling finds them,
    past their ends too; an ellipse and a B-spline have none (the projector's Newton)."""
    import Part
    from anisomesh.freecad.curves import PartCurve

    V = FreeCAD.Vector
    circle = Part.Circle(V(2, 1, 0), V(0, 0, 1), 3)
    geometries = [Part.LineSegment(V(1, 2, 0), V(4, -1, 0)), circle, Part.ArcOfCircle(circle, 0.3, 2.0),
                  Part.ArcOfCircle(Part.Circle(V(2, 1, 0), V(0, 0, -1), 3), 0.3, 2.0),
                  Part.ArcOfCircle(circle, 5.0, 7.5)]
    pts = np.random.default_rng(2).uniform(-4.0, 8.0, (400, 2))
    for g in geometries:
        curve = PartCurve(g, 0)
        t = curve.nearest_params(pts)
        assert ((t >= curve.t0) & (t <= curve.t1)).all(), curve
        dense = curve.point(np.linspace(curve.t0, curve.t1, 200_001))
        brute = np.sqrt(((pts[:, None, :] - dense[None, ::50, :]) ** 2).sum(-1)).min(axis=1)
        d = np.hypot(*(curve.point(t) - pts).T)
        assert (d <= brute + 1e-12).all() and (d >= brute - 2e-3).all(), curve
        fine = np.array([np.hypot(*(dense - p).T).min() for p in pts[:40]])
        assert np.allclose(d[:40], fine, atol=1e-6), curve
    for g in (Part.Ellipse(V(0, 0, 0), 5, 2), Part.BSplineCurve([V(0, 0, 0), V(1, 2, 0), V(3, 1, 0)])):
        assert not hasattr(PartCurve(g, 0), "nearest_params")


def test_part_conics_and_lines_evaluate_in_closed_form_as_part_does():
    """Lines, circles, ellipses and their arcs (one arc on a reversed axis) take the numpy
    closed form, and it agrees with Part's value/getD1/getD2 to round-off off the check
    parameters; a B-spline keeps Part's own evaluation."""
    import Part
    from anisomesh.freecad.curves import PartCurve

    V = FreeCAD.Vector
    circle = Part.Circle(V(2, 1, 0), V(0, 0, 1), 3)
    geometries = [Part.LineSegment(V(1, 2, 0), V(4, -1, 0)), circle, Part.ArcOfCircle(circle, 0.3, 2.0),
                  Part.ArcOfCircle(Part.Circle(V(2, 1, 0), V(0, 0, -1), 3), 0.3, 2.0),
                  Part.Ellipse(V(0, 0, 0), 5, 2), Part.ArcOfEllipse(Part.Ellipse(V(1, 1, 0), 5, 2), 0.2, 1.5)]
    for g in geometries:
        curve = PartCurve(g, 0)
        assert curve._form is not None, curve
        t = np.random.default_rng(1).uniform(curve.t0, curve.t1, 50)
        for k, ours in enumerate((curve.point, curve.derivative, curve.second_derivative)):
            part = np.array([[v.x, v.y] for v in (g.getD2(float(u))[k] for u in t)])
            assert np.abs(ours(t) - part).max() <= 1e-12 * 10.0, (curve, k)
        assert ours(t[0]).shape == (2,)
    spline = Part.BSplineCurve([V(0, 0, 0), V(1, 2, 0), V(3, 1, 0), V(4, 3, 0)])
    assert PartCurve(spline, 0)._form is None


def test_part_curve_jet_is_point_and_derivatives(doc):
    """``jet`` (what the curve projections' Newton steps evaluate) gives point, first and
    second derivative as the three separate calls do, for every geometry type: Part's
    ``getD2`` for B-splines and parabolas, the closed form for lines and conics."""
    sk, _ = all_types_sketch(doc)
    for c in read_sketch(sk).curves:
        t = np.linspace(c.t0, c.t1, 9)
        jet = c.jet(t)
        for got, ref in zip(jet, (c.point(t), c.derivative(t), c.second_derivative(t))):
            assert got.shape == (9, 2), c
            assert np.abs(got - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max()), c
        assert c.jet(c.t0)[0].shape == (1, 2)
