"""Sizes from curvature (issue 14): elements per turn on curved curves, graded away from them."""
import math

import numpy as np
import pytest

import anisomesh
from anisomesh import metric as am
from anisomesh.errors import MetricError
from anisomesh.geometry import BSpline, CircularArc, EllipticalArc, Segment
from anisomesh.metric import tensors as T

LN = math.log(1.3)


def sizes(metric, pts):
    h1, h2, _ = T.tensor_to_sizes(metric(np.asarray(pts, float)))
    assert np.allclose(h1, h2)          # isotropic
    return h1


def test_circle_size_on_the_curve_and_growth_away_from_it():
    circle = CircularArc((0.0, 0.0), 10.0, 0.0, 2 * math.pi)
    m = am.curvature([circle])
    on = 2 * math.pi * 10.0 / 12
    assert m.h_min == pytest.approx(on)
    ang = np.linspace(0, 2 * math.pi, 7)
    for r in (10.0, 13.0, 4.0, 0.0):
        pts = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
        assert np.allclose(sizes(m, pts), on + LN * abs(r - 10.0), rtol=1e-9)
    slower = am.curvature([circle], elements_per_turn=24, gradation=1.1)
    assert sizes(slower, [[15.0, 0.0]])[0] == pytest.approx(on / 2 + math.log(1.1) * 5.0)


def test_ellipse_radius_of_curvature_at_its_vertices():
    a, b = 10.0, 2.0
    m = am.curvature([EllipticalArc((0.0, 0.0), a, b, 0.0, 0.0, 2 * math.pi)])
    h = sizes(m, [[a, 0.0], [0.0, b]])
    assert h == pytest.approx([2 * math.pi * b * b / a / 12, 2 * math.pi * a * a / b / 12], rel=1e-6)


def test_bspline_parabola_vertex_radius():
    """y = x^2 as a quadratic B-spline: curvature 2 at the vertex, radius 1/2."""
    par = BSpline([(-1.0, 1.0), (0.0, -1.0), (1.0, 1.0)], [0, 0, 0, 1, 1, 1], 2)
    m = am.curvature([par], elements_per_turn=12)
    assert sizes(m, [[0.0, 0.0]])[0] == pytest.approx(2 * math.pi * 0.5 / 12, rel=1e-6)
    # at x = 1 the radius is (1 + 4)^1.5 / 2
    assert sizes(m, [[1.0, 1.0]])[0] == pytest.approx(2 * math.pi * 5 ** 1.5 / 2 / 12, rel=1e-6)


def test_straight_curves_impose_nothing():
    square = [Segment((0, 0), (1, 0)), Segment((1, 0), (1, 1)), Segment((1, 1), (0, 0))]
    m = am.curvature(square)
    assert not m.curved
    assert np.all(sizes(m, [[0.5, 0.2], [3.0, 3.0]]) >= 1e3 * math.sqrt(2))
    base = am.constant(0.1, 0.1)
    pts = np.array([[0.5, 0.2], [0.9, 0.5]])
    assert np.allclose(am.intersect(base, m)(pts), base(pts), rtol=1e-9)
    # a segment beside an arc: only the arc counts
    arc = CircularArc((0.0, 0.0), 1.0, 0.0, math.pi)
    mixed = am.curvature([arc, Segment((-1.0, 0.0), (1.0, 0.0))])
    assert mixed.curved == [0]
    assert sizes(mixed, [[0.0, 0.0]])[0] == pytest.approx(2 * math.pi / 12 + LN * 1.0)


def test_clipping_to_h_min_and_h_max():
    tight = CircularArc((0.0, 0.0), 0.01, 0.0, 2 * math.pi)
    gentle = CircularArc((100.0, 0.0), 1000.0, -0.01, 0.01)
    m = am.curvature([tight, gentle], h_min=0.05, h_max=20.0)
    assert sizes(m, [[0.01, 0.0]])[0] == pytest.approx(0.05)
    assert sizes(m, gentle.point(np.array([0.0])))[0] == pytest.approx(20.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(elements_per_turn=0), "elements_per_turn"),
    (dict(elements_per_turn=-3), "elements_per_turn"),
    (dict(elements_per_turn=float("nan")), "elements_per_turn"),
    (dict(h_min=0.0), "h_min"),
    (dict(h_max=float("inf")), "h_max"),
    (dict(h_min=2.0, h_max=1.0), "larger than h_max"),
    (dict(gradation=1.0), "growth factor"),
])
def test_bad_values_are_named(kwargs, match):
    with pytest.raises(MetricError, match=match):
        am.curvature([CircularArc((0.0, 0.0), 1.0, 0.0, math.pi)], **kwargs)


def test_no_curves_is_an_error():
    with pytest.raises(MetricError, match="at least one curve"):
        am.curvature([])


def test_plate_hole_gets_its_elements_per_turn_and_the_rest_the_base_size():
    hole = CircularArc((50.0, 25.0), 5.0, 0.0, 2 * math.pi)
    outer = [Segment((0, 0), (100, 0)), Segment((100, 0), (100, 50)), Segment((100, 50), (0, 50)),
             Segment((0, 50), (0, 0))]
    domain = anisomesh.Domain(outer + [hole])
    base = am.constant(8.0, 8.0)
    plain = anisomesh.generate(domain, base)
    mesh = anisomesh.generate(domain, am.intersect(base, am.curvature(domain.curves, 24)))
    report = anisomesh.verify(mesh, domain, mesh.metric)
    assert report.ok, report.failures
    P = mesh.points
    on_hole = np.abs(np.hypot(P[:, 0] - 50.0, P[:, 1] - 25.0) - 5.0) < 1e-9
    assert 20 <= on_hole.sum() <= 32                     # about 24 per turn
    assert on_hole.sum() > 2 * np.sum(np.abs(np.hypot(plain.points[:, 0] - 50.0,
                                                      plain.points[:, 1] - 25.0) - 5.0) < 1e-9)
    assert mesh.n_triangles < 4 * plain.n_triangles      # graded: not the fine size everywhere


def test_plate_hole_at_twelve_per_turn_is_not_encroached():
    """A 200 x 100 plate, hole radius 10, base 10, 12 per turn (FreeCAD's default): with the
    engine's former sampled encroachment test, node 226 owned a sliver of the hole's edge
    (10, 11) (radii 12 and 15 likewise); the exact predicate (issue 13) keeps it clean."""
    hole = CircularArc((100.0, 50.0), 10.0, 0.0, 2 * math.pi)
    outer = [Segment((0, 0), (200, 0)), Segment((200, 0), (200, 100)), Segment((200, 100), (0, 100)),
             Segment((0, 100), (0, 0))]
    domain = anisomesh.Domain(outer + [hole])
    mesh = anisomesh.generate(domain, am.intersect(am.constant(10.0, 10.0), am.curvature([hole])))
    report = anisomesh.verify(mesh, domain, mesh.metric)
    assert report.ok, report.failures
