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
