"""Curves (points vs formulas, derivatives vs finite differences, validation) and curve ops."""
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.interpolate import BSpline as ScipyBSpline
from scipy.special import binom, ellipe

from anisomesh.errors import GeometryError
from anisomesh.geometry.base import Joined
from anisomesh.geometry import (BSpline, Bezier, CircularArc, Curve, CurveProtocol, EllipticalArc,
                                Segment, ops)

RNG = np.random.default_rng(12345)


def fd(fn, t, h):
    return (fn(t + h) - fn(t - h)) / (2 * h)


def check_derivatives(c, rtol=1e-6):
    # off the knots: finite differences across a knot are only first-order accurate
    t = np.linspace(c.t0, c.t1, 23)[1:-1] + 0.0123 * (c.t1 - c.t0) / 22
    h = 1e-5 * (c.t1 - c.t0)
    d, dd = c.derivative(t), c.second_derivative(t)
    scale1 = np.abs(d).max()
    scale2 = max(np.abs(dd).max(), scale1)
    assert np.abs(fd(c.point, t, h) - d).max() <= rtol * scale1
    assert np.abs(fd(c.derivative, t, h) - dd).max() <= 1e-5 * scale2


def circle_nurbs(center=(0.0, 0.0), r=1.0):
    """Full circle as a degree-2 rational B-spline with 9 poles."""
    cx, cy = center
    sq = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0)]
    pts = [(cx + r * x, cy + r * y) for x, y in sq]
    w = [1, math.sqrt(0.5)] * 4 + [1]
    knots = [0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 4]
    return BSpline(pts, knots, 2, w)


# -- shapes and protocol ------------------------------------------------------------------------

def test_protocol_and_shapes():
    for c in (Segment((0, 0), (1, 2)), CircularArc((1, 1), 0.5, 0, 1), EllipticalArc((0, 0), 2, 1, 0.3, 0, 2),
              Bezier([(0, 0), (1, 1), (2, 0)]), circle_nurbs()):
        assert isinstance(c, Curve) and isinstance(c, CurveProtocol)
        assert c.point(c.t0).shape == (2,)
        assert c.derivative(np.array([c.t0, c.t1])).shape == (2, 2)
        assert c.second_derivative(np.linspace(c.t0, c.t1, 5)).shape == (5, 2)
        assert isinstance(c.describe(), str) and c.describe()


def test_jet_is_point_and_derivatives():
    """``jet`` gives what ``point``, ``derivative`` and ``second_derivative`` give: bit for bit
    where it shares their arithmetic (B-splines, ellipses, a joined view of a B-spline), and
    to rounding for a Bezier curve, whose derivatives come from its de Casteljau triangle."""
    spline = BSpline([(0, 0), (1, 2), (2, -1), (3, 1), (4, 0)], [0, 0, 0, 0, 0.4, 1, 1, 1, 1], 3,
                     [1, 2, 0.5, 1, 1])
    exact = [spline, circle_nurbs(), EllipticalArc((0, 0), 2, 1, 0.3, 0, 2), Segment((0, 0), (1, 2)),
             Joined(spline, (0.0, 1e-7), (4.0, -1e-7))]
    close = [Bezier([(0, 0), (1, 1)]), Bezier([(0, 0), (1, 1), (2, 0)]), Bezier([(0, 0), (1, 3), (2, -2), (3, 0)]),
             Bezier([(0, 0), (1, 2), (2, -1), (3, 3), (4, 0), (5, 1)])]
    for c in exact + close:
        t = np.linspace(c.t0, c.t1, 17)
        p, d1, d2 = c.jet(t)
        want = (c.point(t), c.derivative(t), c.second_derivative(t))
        if c in exact:
            for got, ref in zip((p, d1, d2), want):
                assert np.array_equal(got, ref), c
        else:
            assert np.array_equal(p, want[0]), c
            for got, ref in zip((d1, d2), want[1:]):
                np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * max(1.0, np.abs(ref).max()))
        assert c.jet(c.t0)[0].shape == (1, 2)


# -- segment ------------------------------------------------------------------------------------

def test_segment():
    s = Segment((1, 2), (4, 6))
    assert (s.t0, s.t1) == (0.0, 1.0)
    np.testing.assert_allclose(s.point([0, 0.25, 1]), [[1, 2], [1.75, 3], [4, 6]])
    np.testing.assert_allclose(s.derivative(0.3), [3, 4])
    np.testing.assert_allclose(s.second_derivative([0.1, 0.9]), 0)
    assert s.describe() == "segment (1, 2) -> (4, 6)"


@pytest.mark.parametrize("args, text", [(((0, 0), (0, 0)), "zero-length"),
                                        (((0, np.nan), (1, 0)), "NaN"),
                                        (((0, 0), (np.inf, 0)), "NaN or inf")])
def test_segment_errors(args, text):
    with pytest.raises(GeometryError, match=text):
        Segment(*args)


# -- arcs ---------------------------------------------------------------------------------------

def test_circular_arc():
    c = CircularArc((1, 1), 0.5, 0.2, 2.0)
    t = np.linspace(0.2, 2.0, 11)
    np.testing.assert_allclose(c.point(t), np.c_[1 + 0.5 * np.cos(t), 1 + 0.5 * np.sin(t)], atol=1e-15)
    check_derivatives(c)
    assert "circular arc, centre (1, 1), r=0.5" in c.describe()
    full = CircularArc((0, 0), 2, 1.0, 1.0 + 2 * np.pi)
    assert full.closed and "full circle" in full.describe()
    # end < start: counter-clockwise through the angle 0
    wrap = CircularArc((0, 0), 1, 1.5 * np.pi, 0.5 * np.pi)
    assert wrap.t0 == pytest.approx(1.5 * np.pi) and wrap.t1 == pytest.approx(2.5 * np.pi)
    np.testing.assert_allclose(wrap.point(2 * np.pi), [1, 0], atol=1e-15)


def test_elliptical_arc():
    e = EllipticalArc((1, -1), 3, 1, 0.4, -1, 2.5)
    t = np.linspace(-1, 2.5, 9)
    c, s = np.cos(0.4), np.sin(0.4)
    x, y = 3 * np.cos(t), np.sin(t)
    np.testing.assert_allclose(e.point(t), np.c_[1 + c * x - s * y, -1 + s * x + c * y], atol=1e-14)
    check_derivatives(e)


@pytest.mark.parametrize("make, text", [
    (lambda: CircularArc((0, 0), 0, 0, 1), "radius must be > 0"),
    (lambda: CircularArc((0, 0), -1, 0, 1), "radius must be > 0"),
    (lambda: CircularArc((0, 0), 1, 1, 1), "start == end"),
    (lambda: CircularArc((0, 0), 1, 0, 7), "exceeds a full turn"),
    (lambda: CircularArc((0, np.nan), 1, 0, 1), "NaN"),
    (lambda: EllipticalArc((0, 0), 0, 1, 0, 0, 1), "semi-axes must be > 0"),
    (lambda: EllipticalArc((0, 0), 1, -2, 0, 0, 1), "semi-axes must be > 0"),
    (lambda: EllipticalArc((0, 0), 1, 2, np.inf, 0, 1), "NaN or inf"),
])
def test_arc_errors(make, text):
    with pytest.raises(GeometryError, match=text):
        make()


# -- Bezier -------------------------------------------------------------------------------------

@pytest.mark.parametrize("degree", range(1, 8))
def test_bezier_degrees(degree):
    ctrl = RNG.normal(size=(degree + 1, 2))
    b = Bezier(ctrl)
    assert b.degree == degree
    t = np.linspace(0, 1, 17)
    basis = np.array([binom(degree, i) * t ** i * (1 - t) ** (degree - i) for i in range(degree + 1)])
    np.testing.assert_allclose(b.point(t), basis.T @ ctrl, atol=1e-13)
    np.testing.assert_allclose(b.point(0), ctrl[0], atol=1e-15)
    np.testing.assert_allclose(b.point(1), ctrl[-1], atol=1e-15)
    np.testing.assert_allclose(b.derivative(0), degree * (ctrl[1] - ctrl[0]), atol=1e-13)
    check_derivatives(b)


@pytest.mark.parametrize("ctrl, text", [([(1, 1)], "at least 2"), ([(1, 1), (1, 1), (1, 1)], "coincide"),
                                        ([(0, 0), (np.nan, 1)], "NaN")])
def test_bezier_errors(ctrl, text):
    with pytest.raises(GeometryError, match=text):
        Bezier(ctrl)


# -- B-spline -----------------------------------------------------------------------------------

def test_bspline_matches_scipy_and_interpolates_ends():
    ctrl = RNG.normal(size=(7, 2))
    knots = [0, 0, 0, 0, 0.3, 0.5, 0.6, 1, 1, 1, 1]
    b = BSpline(ctrl, knots, 3)
    t = np.linspace(0, 1, 41)
    np.testing.assert_allclose(b.point(t), ScipyBSpline(np.array(knots, float), ctrl, 3)(t), atol=1e-14)
    np.testing.assert_allclose(b.point([0, 1]), ctrl[[0, -1]], atol=1e-14)
    assert not b.rational and "B-spline of degree 3, 7 poles" in b.describe()
    check_derivatives(b)


def test_rational_bspline_circle_is_exact():
    c = circle_nurbs((1, 2), 1.5)
    t = np.linspace(c.t0, c.t1, 401)
    r = np.hypot(*(c.point(t) - [1, 2]).T)
    assert np.abs(r - 1.5).max() < 1e-14
    assert c.rational and c.closed
    # tangent is perpendicular to the radius; derivatives match finite differences
    d = c.derivative(t)
    assert np.abs(np.einsum("ij,ij->i", d, c.point(t) - [1, 2])).max() < 1e-12
    check_derivatives(c)
    assert ops.arc_length(c) == pytest.approx(3 * np.pi, rel=1e-11)


def test_unclamped_and_periodic_knots_are_converted():
    ctrl = RNG.normal(size=(7, 2))
    knots = np.arange(11.0)  # uniform, unclamped: valid range [3, 7]
    b = BSpline(ctrl, knots, 3)
    assert (b.t0, b.t1) == (3.0, 7.0)
    assert np.all(b.knots[:4] == 3) and np.all(b.knots[-4:] == 7)
    t = np.linspace(3, 7, 33)
    np.testing.assert_allclose(b.point(t), ScipyBSpline(knots, ctrl, 3)(t), atol=1e-13)
    np.testing.assert_allclose(b.derivative(t), ScipyBSpline(knots, ctrl, 3).derivative()(t), atol=1e-12)
    # periodic: wrapped poles give a closed curve
    base = RNG.normal(size=(5, 2))
    per = BSpline(np.vstack([base, base[:3]]), np.arange(12.0), 3)
    assert per.closed
    # rational, unclamped: conversion in homogeneous coordinates keeps the curve
    w = RNG.uniform(0.5, 2, 7)
    rb = BSpline(ctrl, knots, 3, w)
    h = ScipyBSpline(knots, np.c_[ctrl * w[:, None], w], 3)(t)
    np.testing.assert_allclose(rb.point(t), h[:, :2] / h[:, 2:], atol=1e-13)


@pytest.mark.parametrize("args, text", [
    (([(0, 0), (1, 1), (2, 0)], [0, 0, 0, 1, 1], 2), "length 5, expected"),
    (([(0, 0), (1, 1), (2, 0)], [0, 0, 1, 0.5, 1, 1], 2), "non-decreasing"),
    (([(0, 0), (1, 1), (2, 0)], [0, 0, 0, 0, 0, 0], 2), "empty parameter range"),
    (([(0, 0), (1, 1), (2, 0)], [0, 0, 0, 1, 1, 1], 2, [1, 0, 1]), "weights must be > 0"),
    (([(0, 0), (1, 1), (2, 0)], [0, 0, 0, 1, 1, 1], 2, [1, 1]), "weights"),
    (([(0, 0), (1, 1), (2, 0), (3, 1)], [0, 0, 0.5, 0.5, 1, 1], 1), "multiplicity 2 > degree 1"),
    (([(0, 0), (1, 1), (2, 0)], [0, 0, 0, 1, 1, 1], 0), "degree must be an integer >= 1"),
    (([(0, 0), (1, 1)], [0, 0, 0, 1, 1], 2), "at least 3 control points"),
    (([(2, 2)] * 3, [0, 0, 0, 1, 1, 1], 2), "coincide"),
    (([(0, 0), (1, np.nan), (2, 0)], [0, 0, 0, 1, 1, 1], 2), "NaN"),
    (([(0, 0), (1, 1), (2, 0), (3, 1), (4, 0)], [0, 0, 0, 0.5, 0.5, 1, 1, 1], 2), "corner"),
])
def test_bspline_errors(args, text):
    with pytest.raises(GeometryError, match=text):
        BSpline(*args)


def test_bspline_c0_knot_with_continuous_tangent_is_accepted():
    # degree-2 pieces joined at a double knot with collinear poles (1,0),(2,0),(3,0)
    b = BSpline([(0, 1), (1, 0), (2, 0), (3, 0), (4, 1)], [0, 0, 0, 0.5, 0.5, 1, 1, 1], 2)
    np.testing.assert_allclose(b.point(0.5), [2, 0], atol=1e-15)


# -- ops ----------------------------------------------------------------------------------------

def test_arc_length():
    assert ops.arc_length(CircularArc((1, 1), 0.5, 0, 2 * np.pi)) == pytest.approx(np.pi, rel=1e-13)
    e = EllipticalArc((0, 0), 2, 1, 0.3, 0, 2 * np.pi)
    assert ops.arc_length(e) == pytest.approx(8 * ellipe(1 - 0.25), rel=1e-12)
    b = Bezier([(0, 0), (1, 2), (3, -1), (4, 0)])
    ref = quad(lambda t: float(np.hypot(*b.derivative(t))), 0, 1, epsabs=0, epsrel=1e-13, limit=200)[0]
    assert ops.arc_length(b) == pytest.approx(ref, rel=1e-10)
    assert ops.arc_length(b, 0.7, 0.2) == pytest.approx(-ops.arc_length(b, 0.2, 0.7), rel=1e-14)
    assert ops.arc_length(Segment((0, 0), (3, 4)), 0.5, 0.5) == 0.0


def aniso(points):
    """Metric with sizes h1 = 0.02 + 0.3|x - 0.5| along x, h2 = 0.1 along y."""
    p = np.asarray(points)
    m = np.zeros((len(p), 2, 2))
    m[:, 0, 0] = 1 / (0.02 + 0.3 * np.abs(p[:, 0] - 0.5)) ** 2
    m[:, 1, 1] = 1 / 0.1 ** 2
    return m


def test_metric_length():
    s = Segment((0, 0), (1, 1))
    def const(p):
        return np.broadcast_to(np.diag([100.0, 1.0]), (len(p), 2, 2))
    assert ops.metric_length(s, const) == pytest.approx(np.sqrt(101), rel=1e-13)
    b = Bezier([(0, 0), (0.4, 1), (0.7, -0.5), (1, 0.2)])

    def speed(t):
        d, m = b.derivative(t), aniso(b.point(np.array([t])))[0]
        return float(np.sqrt(d @ m @ d))

    ref = quad(speed, 0, 1, epsabs=0, epsrel=1e-12, limit=500, points=[0.5])[0]
    assert ops.metric_length(b, aniso) == pytest.approx(ref, rel=1e-8)


def test_split_by_metric_length():
    b = Bezier([(0, 0), (0.4, 1), (0.7, -0.5), (1, 0.2)])
    total = ops.metric_length(b, aniso)
    t = ops.split_by_metric_length(b, aniso, target=1.0)
    assert t[0] == 0.0 and t[-1] == 1.0 and np.all(np.diff(t) > 0)
    assert len(t) - 1 == max(1, round(total))
    pieces = [ops.metric_length(b, aniso, a, c) for a, c in zip(t[:-1], t[1:])]
    np.testing.assert_allclose(pieces, total / (len(t) - 1), rtol=1e-7)
    sub = ops.split_by_metric_length(b, aniso, 0.2, 0.6, target=2.5)
    assert sub[0] == 0.2 and sub[-1] == 0.6
    short = ops.split_by_metric_length(Segment((0, 0), (0.01, 0)), aniso, target=1.0)
    np.testing.assert_array_equal(short, [0.0, 1.0])


def test_split_pieces_at_once_as_one_by_one():
    """Pieces of three curves (a varying metric, a kink of the metric on one) split together
    give each piece's parameters bit for bit as split alone: evaluations are shared, every
    sum is a piece's own."""
    b = Bezier([(0, 0), (0.4, 1), (0.7, -0.5), (1, 0.2)])
    arc = CircularArc((0.3, 0.1), 0.8, 0.2, 2.6)
    seg = Segment((0.0, -0.3), (1.2, 0.9))

    def kinked(xy):
        h = 0.02 + 0.3 * np.abs(xy[:, 0] - 0.45)
        out = np.zeros((len(xy), 2, 2))
        out[:, 0, 0], out[:, 1, 1] = 1 / h ** 2, 4.0
        return out

    pieces = [(b, 0.0, 0.4), (arc, 0.2, 1.9), (b, 0.4, 1.0), (seg, 0.0, 1.0), (arc, 1.9, 2.6)]
    together = ops.split_pieces_by_metric_length(pieces, kinked, target=1.3)
    for (curve, ta, tb), t in zip(pieces, together):
        alone = ops.split_by_metric_length(curve, kinked, ta, tb, target=1.3)
        assert t.tobytes() == alone.tobytes() and t[0] == ta and t[-1] == tb
        lengths = [ops.metric_length(curve, kinked, u, v) for u, v in zip(t[:-1], t[1:])]
        np.testing.assert_allclose(lengths, np.mean(lengths), rtol=1e-6)
    assert sum(len(t) - 1 for t in together) > 20
    with pytest.raises(ValueError):
        ops.split_pieces_by_metric_length([(seg, 0.5, 0.5)], kinked)


def test_equidistant_parameter():
    b = Bezier([(0, 0), (1, 2), (3, -1), (4, 0)])
    ma, mb = np.eye(2), np.array([[4.0, 1.0], [1.0, 2.0]])
    t = ops.equidistant_parameter(b, 0, 1, b.point(0), ma, b.point(1), mb)
    q = b.point(t)
    da, db = q - b.point(0), q - b.point(1)
    assert 0 < t < 1
    assert da @ ma @ da == pytest.approx(db @ mb @ db, rel=1e-12)


def test_sample_turning_project():
    c = CircularArc((0, 0), 2, 0, 2 * np.pi)
    np.testing.assert_allclose(ops.sample(c, 0, np.pi, 2), [[2, 0], [0, 2], [-2, 0]], atol=1e-15)
    assert ops.turning_angle(c) == pytest.approx(2 * np.pi, rel=1e-12)
    assert ops.turning_angle(Segment((0, 0), (1, 1))) == 0.0
    s_curve = Bezier([(0, 0), (1, 1), (2, -1), (3, 0)])  # turns one way, then back
    ang = np.unwrap(np.arctan2(*s_curve.derivative(np.linspace(0, 1, 20001))[:, ::-1].T))
    assert ops.turning_angle(s_curve) == pytest.approx(np.abs(np.diff(ang)).sum(), rel=1e-6)
    assert ops.project(c, (0, 5)) == pytest.approx(np.pi / 2, abs=1e-12)
    np.testing.assert_allclose(ops.project(c, [(-3, 0), (1, -1)]), [np.pi, 1.75 * np.pi], atol=1e-12)
    assert ops.project(Segment((0, 0), (1, 0)), (2, 5)) == 1.0
    assert ops.project(Segment((0, 0), (1, 0)), (0.3, 5)) == pytest.approx(0.3, abs=1e-14)


def test_green_area_and_describe():
    c = CircularArc((3, -1), 2, 0, 2 * np.pi)
    assert ops.green_area(c, origin=(3, -1)) == pytest.approx(4 * np.pi, rel=1e-13)
    assert ops.green_area(c) == pytest.approx(4 * np.pi, rel=1e-13)
    assert ops.describe(c).startswith("circular arc")

    class Bare:
        t0, t1 = 0.0, 1.0

    assert ops.describe(Bare()) == "Bare"


def test_split_by_metric_length_stops_at_converged_roots(monkeypatch):
    """Cut parameters whose Newton step rounds to nothing are converged: they stay put
    instead of bisecting back from the far end of their bracket (the arc of the ``curves``
    example took 40 quadrature rounds for three such roots, 6 now), and every piece has the
    same metric length."""
    from anisomesh import metric as am

    arc = CircularArc((3.0, 1.0), 1.0, -0.5 * np.pi, 0.5 * np.pi)
    metric = am.constant(0.25, 0.025, np.radians(30.0))
    rounds = []
    gl = ops._gl_rows
    monkeypatch.setattr(ops, "_gl_rows", lambda *args: rounds.append(1) or gl(*args))
    t = ops.split_by_metric_length(arc, metric)
    assert len(rounds) <= 10
    pieces = np.array([ops.metric_length(arc, metric, a, b) for a, b in zip(t[:-1], t[1:])])
    assert np.abs(pieces - pieces.mean()).max() < 1e-9 * pieces.mean()
