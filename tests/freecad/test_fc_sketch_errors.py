"""Sketch errors name the sketch geometry index and what is wrong."""
from __future__ import annotations

import pytest

import FreeCAD
import Part

from anisomesh.freecad.sketch import SketchError, build_domain, read_sketch

V = FreeCAD.Vector
SQUARE = [((0, 0), (10, 0)), ((10, 0), (10, 10)), ((10, 10), (0, 10)), ((0, 10), (0, 0))]


def sketch(doc, segments, extra=()):
    sk = doc.addObject("Sketcher::SketchObject", "S")
    for a, b in segments:
        sk.addGeometry(Part.LineSegment(V(*a, 0), V(*b, 0)), False)
    for g in extra:
        sk.addGeometry(g, False)
    doc.recompute()
    return sk


def error_of(sk) -> SketchError:
    with pytest.raises(SketchError) as info:
        build_domain(read_sketch(sk))
    return info.value


def test_open_profile_names_the_loose_ends(doc):
    e = error_of(sketch(doc, SQUARE[:3] + [((0, 10), (0, 1))]))
    assert e.geometry == (0, 3)
    assert "open profile" in str(e) and "geometry 0 at (0, 0)" in str(e) and "geometry 3 at (0, 1)" in str(e)


def test_crossing_curves_are_named(doc):
    e = error_of(sketch(doc, SQUARE, [Part.Circle(V(10, 5, 0), V(0, 0, 1), 2)]))
    assert e.geometry == (1, 4)
    assert "sketch geometry 1 (LineSegment) and sketch geometry 4 (Circle) cross" in str(e)
    assert e.point is not None and abs(e.point[0] - 10) < 1e-9


def test_overlapping_geometry_is_named(doc):
    e = error_of(sketch(doc, SQUARE + [((2, 0), (6, 0))]))
    assert set(e.geometry) == {0, 4}
    assert "sketch geometry 4" in str(e) and "sketch geometry 0" in str(e)


def test_self_intersecting_spline_is_named(doc):
    loop = Part.BSplineCurve()
    loop.buildFromPoles([V(2, 2, 0), V(8, 8, 0), V(8, 2, 0), V(2, 8, 0)])
    e = error_of(sketch(doc, SQUARE, [loop]))
    assert 4 in e.geometry and "sketch geometry 4 (BSplineCurve)" in str(e)


def test_messages_name_sketch_geometry_not_the_domains_curve_numbers(doc):
    """A construction line and a point before the profile shift the Domain's curve numbers
    away from the sketch's geometry indices; the error's fields and text use the latter."""
    sk = doc.addObject("Sketcher::SketchObject", "S")
    sk.addGeometry(Part.LineSegment(V(-5, -5, 0), V(-4, -4, 0)), True)        # 0: construction
    for a, b in SQUARE:                                                        # 1..4
        sk.addGeometry(Part.LineSegment(V(*a, 0), V(*b, 0)), False)
    sk.addGeometry(Part.Circle(V(10, 5, 0), V(0, 0, 1), 2), False)            # 5: crosses 2
    doc.recompute()
    e = error_of(sk)
    assert e.geometry == (2, 5) and abs(e.point[0] - 10) < 1e-9
    assert str(e).startswith("sketch 'S': sketch geometry 2 (LineSegment) and sketch geometry 5 "
                             "(Circle) cross at (10, ")
    assert "curve 1" not in str(e) and "curve 4" not in str(e)


def test_t_junction_says_which_geometry_to_split(doc):
    e = error_of(sketch(doc, SQUARE + [((5, 0), (5, 10))]))
    assert 4 in e.geometry and len(e.geometry) == 2
    other = (set(e.geometry) - {4}).pop()
    assert other in (0, 2)
    assert f"lies on sketch geometry {other} (LineSegment) (a T-junction): split geometry {other} there" in str(e)
    assert str(e).startswith("sketch 'S': the end of sketch geometry 4 (LineSegment) at (5, ")


def test_open_profile_says_how_far_apart_the_loose_ends_are(doc):
    e = error_of(sketch(doc, SQUARE[:3] + [((0, 10), (0, 1))]))
    assert e.point == (0.0, 0.0)
    assert str(e).endswith("is joined to no other geometry (the closest two loose ends are 1 apart)")
