"""Domain: regions and the domain rule, left/right labels, pieces, small angles, area, errors."""
import numpy as np
import pytest

from anisomesh.errors import GeometryError, IntersectionError, NoRegionError
from anisomesh.geometry import BSpline, Bezier, CircularArc, Domain, EllipticalArc, Segment, ops


def polygon(points):
    pts = [tuple(p) for p in points]
    return [Segment(pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts))]


def square(x0=0.0, y0=0.0, s=1.0):
    return polygon([(x0, y0), (x0 + s, y0), (x0 + s, y0 + s), (x0, y0 + s)])


def circle(c, r):
    return CircularArc(c, r, 0.0, 2 * np.pi)


def check_invariants(d):
    """Array shapes, exact vertices on their curves, piece ends at their vertices."""
    k, v = len(d.piece_curve), len(d.vertices)
    assert d.piece_t.shape == (k, 2) and d.piece_vertices.shape == (k, 2)
    assert np.all(d.piece_t[:, 0] < d.piece_t[:, 1])
    assert d.vertex_kind.shape == d.vertex_curve.shape == d.vertex_param.shape == (v,)
    on = d.vertex_kind < 2
    for i in np.nonzero(on)[0]:
        p = d.curves[d.vertex_curve[i]].point(d.vertex_param[i])
        assert np.hypot(*(p - d.vertices[i])) <= d.point_on_curve_tolerance
    for (c, (ta, tb), (va, vb)) in zip(d.piece_curve, d.piece_t, d.piece_vertices):
        assert np.hypot(*(d.curves[c].point(ta) - d.vertices[va])) <= d.tol
        assert np.hypot(*(d.curves[c].point(tb) - d.vertices[vb])) <= d.tol
    split = d.vertex_kind == 1
    assert np.all(np.isnan(d.vertex_param[d.vertex_kind == 2]))
    assert np.all(d.vertex_curve[d.vertex_kind == 2] == -1)
    assert split.sum() == k - len(d.curves)
    assert np.all(d.piece_left_region < len(d.regions)) and np.all(d.piece_right_region < len(d.regions))
    for c, (ta, tb) in zip(d.piece_curve, d.piece_t):
        assert ops.turning_angle(d.curves[c], ta, tb) <= d.max_turn + 1e-9
    assert abs(sum(r.area for r in d.regions) - d.area) <= 1e-2 * d.area  # polygons: plots only
    assert repr(d).startswith(f"Domain({len(d.curves)} curves")


def test_square():
    d = Domain(square())
    check_invariants(d)
    assert len(d.regions) == 1 and d.area == pytest.approx(1.0, rel=1e-13)
    assert len(d.vertices) == 4 and np.all(d.vertex_kind == 0)
    np.testing.assert_array_equal(d.piece_left_region, 0)  # counter-clockwise: inside on the left
    np.testing.assert_array_equal(d.piece_right_region, -1)
    assert d.bbox == (0.0, 0.0, 1.0, 1.0) and d.size == pytest.approx(np.sqrt(2))
    assert d.tol == pytest.approx(1e-7 * np.sqrt(2)) and d.point_on_curve_tolerance == pytest.approx(1e-9 * np.sqrt(2))
    assert d.small_angles == []


def test_square_clockwise_labels():
    d = Domain(polygon([(0, 0), (0, 1), (1, 1), (1, 0)]))
    np.testing.assert_array_equal(d.piece_left_region, -1)
    np.testing.assert_array_equal(d.piece_right_region, 0)
    assert d.area == pytest.approx(1.0, rel=1e-13)


def test_square_with_hole_and_island():
    d = Domain(square(s=4) + [circle((2, 2), 1)])
    check_invariants(d)
    assert len(d.regions) == 1 and d.area == pytest.approx(16 - np.pi, rel=1e-12)
    hole = d.piece_curve == 4
    assert np.all(d.piece_left_region[hole] == -1) and np.all(d.piece_right_region[hole] == 0)
    assert len(d.regions[0].interiors) == 1

    d = Domain(square(s=4) + [circle((2, 2), 1), circle((2, 2), 0.5)])
    check_invariants(d)
    assert len(d.regions) == 2
    assert d.area == pytest.approx(16 - np.pi + np.pi / 4, rel=1e-12)
    np.testing.assert_allclose(d.region_area, [16 - np.pi, np.pi / 4], rtol=1e-12)
    island = d.piece_curve == 5
    assert np.all(d.piece_left_region[island] == 1) and np.all(d.piece_right_region[island] == -1)


def test_square_with_chord_has_two_regions():
    d = Domain(square() + [Segment((0, 0), (1, 1))])
    check_invariants(d)
    assert len(d.regions) == 2
    np.testing.assert_allclose(d.region_area, [0.5, 0.5], rtol=1e-13)
    chord = d.piece_curve == 4
    # bottom edge (curve 0) borders region 0; the chord has region 1 on its left, 0 on its right
    assert d.piece_left_region[0] == 0
    assert d.piece_left_region[chord][0] == 1 and d.piece_right_region[chord][0] == 0
    # the chord splits two right angles into four 45 degree corners
    assert len(d.small_angles) == 4
    assert all(a == pytest.approx(np.pi / 4) for *_, a in d.small_angles)


def test_square_with_internal_open_polyline():
    d = Domain(square() + [Segment((0.2, 0.2), (0.5, 0.3)), Segment((0.5, 0.3), (0.7, 0.8))],
               points=[(0.8, 0.2)])
    check_invariants(d)
    assert len(d.regions) == 1 and d.area == pytest.approx(1.0, rel=1e-13)
    inner = d.piece_curve >= 4
    assert np.all(d.piece_left_region[inner] == 0) and np.all(d.piece_right_region[inner] == 0)
    assert d.vertex_kind[-1] == 2 and np.allclose(d.vertices[-1], (0.8, 0.2))
    np.testing.assert_array_equal(d.points, [(0.8, 0.2)])
    # a chain hanging from the boundary is internal too
    d = Domain(square() + [Segment((1, 0), (0.5, 0.5))])
    assert len(d.regions) == 1 and np.all(d.piece_left_region == 0)


def test_full_circle_only():
    d = Domain([circle((1, 1), 0.5)])
    check_invariants(d)
    assert len(d.regions) == 1 and d.area == pytest.approx(np.pi / 4, rel=1e-13)
    assert len(d.piece_curve) >= 3 and d.vertex_kind[0] == 0 and np.all(d.vertex_kind[1:] == 1)
    np.testing.assert_allclose(d.piece_t[0, 0], 0.0)
    np.testing.assert_allclose(d.piece_t[-1, 1], 2 * np.pi)
    assert d.piece_vertices[0, 0] == d.piece_vertices[-1, 1] == 0


def test_closed_curves_get_three_pieces():
    d = Domain([EllipticalArc((0, 0), 2, 1, 0.2, 0, 2 * np.pi)], max_turn=10.0)
    assert len(d.piece_curve) == 3
    assert d.area == pytest.approx(2 * np.pi, rel=1e-12)


def test_arc_bezier_lines_arrangement():
    outer = [Segment((0, 0), (3, 0)), CircularArc((3, 1), 1, -np.pi / 2, np.pi / 2), Segment((3, 2), (2, 2)),
             Bezier([(2, 2), (1.5, 3), (0.5, 1), (0, 2)]), Segment((0, 2), (0, 0))]
    d = Domain(outer + [circle((1.5, 1), 0.4)])
    check_invariants(d)
    bez = Bezier([(2, 2), (1.5, 3), (0.5, 1), (0, 2)])
    # rectangle [0,3]x[0,2], plus the half disk, plus (Bezier minus its chord y = 2 from x=2 to
    # x=0, whose Green integral is 2), minus the hole
    expected = 6 + np.pi / 2 + (ops.green_area(bez) - 2.0) - np.pi * 0.16
    assert d.area == pytest.approx(expected, rel=1e-11)
    assert len(d.regions) == 1
    assert np.all(d.piece_left_region[d.piece_curve < 5] == 0)
    assert np.all(d.piece_right_region[d.piece_curve == 5] == 0)
    # the Bezier meets the left edge at about 26.6 degrees inside the domain
    (v, pi, pj, ang), = d.small_angles
    assert np.allclose(d.vertices[v], (0, 2))
    assert ang == pytest.approx(np.arctan(0.5), rel=1e-9)
    assert {d.piece_curve[pi], d.piece_curve[pj]} == {3, 4}


def test_thin_wedge_small_angle():
    a = np.radians(30)
    d = Domain([Segment((0, 0), (1, 0)), Segment((1, 0), (np.cos(a), np.sin(a))),
                Segment((np.cos(a), np.sin(a)), (0, 0))])
    check_invariants(d)
    apex = [s for s in d.small_angles if np.allclose(d.vertices[s[0]], (0, 0))]
    assert len(apex) == 1 and apex[0][3] == pytest.approx(a, rel=1e-12)
    assert len(d.small_angles) == 1  # the two base angles are 75 degrees
    # the outside (330 degrees) does not count; a reversed wedge reports the same angle
    d2 = Domain([Segment((0, 0), (np.cos(a), np.sin(a))), Segment((np.cos(a), np.sin(a)), (1, 0)),
                 Segment((1, 0), (0, 0))])
    assert [s[3] for s in d2.small_angles] == pytest.approx([a])


def test_endpoints_join_within_tolerance_and_rational_circle():
    eps = 1e-9
    d = Domain(polygon([(0, 0), (1, 0), (1, 1)])[:2] + [Segment((1, 1 + eps), (0, eps))])
    assert len(d.vertices) == 3 and d.area == pytest.approx(0.5, rel=1e-6)
    w = [1, np.sqrt(0.5)] * 4 + [1]
    sq = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0)]
    nurbs = BSpline(sq, [0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 4], 2, w)
    d = Domain([nurbs])
    assert d.area == pytest.approx(np.pi, rel=1e-12)


def test_joined_ends_are_moved_onto_their_vertex():
    """A gap below the join tolerance is closed in the curves the domain holds, not only in
    its vertex list: the held curve passes through the vertex and the area is the closed one."""
    gap = 2e-8
    arc = CircularArc((0.5, 1.0), 0.5, 0.0, np.pi)
    curves = [Segment((0, 0), (1, 0)), Segment((1, 0), (1, 1)), arc, Segment((0, 1), (0, gap))]
    d = Domain(curves)
    assert gap < d.tol and np.count_nonzero(d.vertex_kind == 0) == 4
    assert d.curves[:3] == curves[:3]                      # exact or round-off joins: held as given
    end = d.curves[3].point(d.curves[3].t1)
    assert np.hypot(*(end - d.vertices[0])) <= 1e-15
    assert np.hypot(*(d.curves[3].point(0.5) - (0, 0.5))) <= 1e-15        # moved linearly in t
    np.testing.assert_allclose(d.curves[3].derivative(0.3), [0, -1])
    assert d.area == pytest.approx(1 + np.pi / 8, rel=1e-12)
    assert "end moved by 2e-08" in d.curves[3].describe()
    check_invariants(d)


def test_pieces_sharing_both_ends_and_hull_overlaps_are_split():
    r = np.hypot(0.5, 2)
    arc = CircularArc((0.5, -2), r, np.arctan2(2, 0.5), np.arctan2(2, -0.5))  # shallow arc over [0,1]
    d = Domain([Segment((0, 0), (1, 0)), arc])
    check_invariants(d)
    assert len(d.piece_curve) == 3 and np.sum(d.piece_curve == 1) == 2
    # a Bezier bulging towards the bottom edge: its hull would meet the bottom edge's hull
    cs = [Segment((0, 0), (4, 0)), Segment((4, 0), (4, 2)), Bezier([(4, 2), (3, 2), (2, 0.3), (1, 2)]),
          Segment((1, 2), (0, 2)), Segment((0, 2), (0, 0))]
    d = Domain(cs)
    check_invariants(d)
    assert np.sum(d.piece_curve == 2) >= 2
    from anisomesh.geometry.pieces import _hull
    hulls = [_hull(d.curves[c], ta, tb) for c, (ta, tb) in zip(d.piece_curve, d.piece_t)]
    for p in range(len(hulls)):
        for q in range(p + 1, len(hulls)):
            if not set(d.piece_vertices[p]) & set(d.piece_vertices[q]):
                assert not hulls[p].intersects(hulls[q])


def test_isolated_points_merge_and_sort():
    d = Domain(square(), points=[(0.5, 0.5), (0, 0), (0.5, 0.5 + 1e-12), (0.25, 0.75)])
    np.testing.assert_array_equal(d.points, [(0.5, 0.5), (0.25, 0.75)])
    np.testing.assert_array_equal(d.vertex_kind[-2:], [2, 2])


# -- errors -------------------------------------------------------------------------------------

def test_crossing_names_both_curves_and_point():
    with pytest.raises(IntersectionError, match=r"curve 0 .* and curve 4 .* cross at \(0.5, 0\)") as e:
        Domain(square() + [Segment((0.5, -0.5), (0.5, 0.5))])
    assert e.value.curves == (0, 4) and e.value.point == pytest.approx((0.5, 0.0))


def test_t_junction():
    with pytest.raises(IntersectionError, match=r"end point of curve 4 .* lies on the interior of curve 0") as e:
        Domain(square() + [Segment((0.5, 0), (0.5, 0.5))])
    assert e.value.point == pytest.approx((0.5, 0.0))


def test_overlap_and_tangency():
    with pytest.raises(IntersectionError, match=r"curve 0 .* and curve 4 .* overlap") as e:
        Domain(square() + [Segment((0, 0), (1, 0))])
    assert e.value.curves == (0, 4)
    # a partial overlap: an end point lies on the other curve
    with pytest.raises(IntersectionError, match=r"end point of curve 4 .* lies on the interior of curve 1"):
        Domain(square() + [Segment((1, 0.2), (1, 0.8)), Segment((1, 0.8), (0.5, 0.5)),
                           Segment((0.5, 0.5), (1, 0.2))])
    with pytest.raises(IntersectionError, match=r"curve 0 .* and curve 4 .* touch") as e:
        Domain(square() + [circle((0.5, 0.5), 0.5)])
    assert e.value.point == pytest.approx((0.5, 0.0), abs=1e-4)


def test_curve_crossing_arc():
    with pytest.raises(IntersectionError, match=r"curve 4 .* and curve 5 .* cross") as e:
        Domain(square(s=4) + [circle((2, 2), 1), Segment((1.5, 1.5), (3.5, 3.5))])
    p = np.array(e.value.point)
    assert np.hypot(*(p - 2)) == pytest.approx(1.0, abs=1e-9)


def test_self_intersection():
    loop = Bezier([(0, 0), (3, 2), (-1, 2), (2, 0)])  # a cubic with a loop
    with pytest.raises(IntersectionError, match=r"curve 0 .* intersects itself") as e:
        Domain([loop, Segment((2, 0), (0, 0))])
    assert e.value.curves == (0, 0)


def test_irregular_and_degenerate_curves():
    with pytest.raises(GeometryError, match=r"curve 0 \(Bezier.*not regular: zero derivative at t=0.5") as e:
        Domain([Bezier([(0, 0), (2, 1), (0, 1), (2, 0)]), Segment((2, 0), (0, 0))])
    assert e.value.curve == 0

    class Broken:
        t0, t1 = 0.0, 1.0

        def point(self, t):
            t = np.asarray(t, dtype=float)
            return np.stack([t, np.where(t > 0.5, np.nan, 0.0)], axis=-1)

        def derivative(self, t):
            return np.stack([np.ones_like(np.asarray(t, float)), np.zeros_like(np.asarray(t, float))], axis=-1)

    with pytest.raises(GeometryError, match=r"curve 1 \(Broken\) evaluates to NaN"):
        Domain([Segment((0, 0), (1, 0)), Broken()])


def test_no_region():
    with pytest.raises(NoRegionError, match="no closed region.*open end"):
        Domain([Segment((0, 0), (1, 0)), Segment((1, 0), (1, 1))])
    with pytest.raises(NoRegionError):
        Domain([])
    with pytest.raises(NoRegionError, match=r"closest two open ends are 1e-05 apart"):
        Domain([Segment((0, 0), (1, 0)), Segment((1, 0), (1, 1)), Segment((1, 1), (0, 1e-5))])


def test_curves_and_points_outside_every_region():
    with pytest.raises(GeometryError, match=r"curve 4 .* lies outside every region") as e:
        Domain(square() + [Segment((2, 2), (3, 3))])
    assert e.value.curve == 4
    with pytest.raises(GeometryError, match=r"curve 5 .* lies outside every region"):
        Domain(square(s=4) + [circle((2, 2), 1), Segment((1.8, 2), (2.2, 2))])
    with pytest.raises(GeometryError, match=r"isolated point \(1.5, 0.5\) lies outside every region"):
        Domain(square(), points=[(1.5, 0.5)])
    with pytest.raises(GeometryError, match=r"isolated point 0 \(0.5, 0\) lies on curve 0"):
        Domain(square(), points=[(0.5, 0)])
    with pytest.raises(GeometryError, match="NaN"):
        Domain(square(), points=[(np.nan, 0.5)])


class ProtocolEllipse:
    """A curve with only the protocol (t0, t1, point, derivative), as the FreeCAD curves."""

    t0, t1 = 0.0, 2 * np.pi

    def point(self, t):
        t = np.asarray(t, dtype=float)
        return np.stack([2 * np.cos(t), np.sin(t)], axis=-1)

    def derivative(self, t):
        t = np.asarray(t, dtype=float)
        return np.stack([-2 * np.sin(t), np.cos(t)], axis=-1)


def test_protocol_curve_and_close_curves():
    d = Domain([ProtocolEllipse(), circle((0, 0), 0.5)])
    check_invariants(d)
    assert d.area == pytest.approx(2 * np.pi - np.pi / 4, rel=1e-12)
    # two circles 1e-4 apart: valid, the thin annulus is a hole between square and inner disk
    d = Domain(square(s=4) + [circle((2, 2), 1), circle((2, 2), 1 - 1e-4)])
    assert len(d.regions) == 2
    assert d.area == pytest.approx(16 - np.pi + np.pi * (1 - 1e-4) ** 2, rel=1e-12)


def test_bridge_between_outer_boundary_and_hole():
    """A loop joined to the outer boundary by a chain is part of the same component, so by the
    odd-nesting rule the disk it bounds is a second region, not a hole."""
    hole = CircularArc((2, 2), 1, 1.25 * np.pi, 3.25 * np.pi)  # starts where the bridge ends
    d = Domain(square(s=4) + [hole, Segment((0, 0), hole.point(hole.t0))])
    check_invariants(d)
    assert len(d.regions) == 2
    np.testing.assert_allclose(d.region_area, [16 - np.pi, np.pi], rtol=1e-12)
    bridge = d.piece_curve == 5
    assert np.all(d.piece_left_region[bridge] == 0) and np.all(d.piece_right_region[bridge] == 0)


def circle_spline(radius, arc_degrees, knots_inner):
    """A full circle as a rational quadratic B-spline, one conic arc per knot span.

    Arcs of unequal angles joined at double knots: the parametric speed jumps at the knots
    (tangent direction continuous), so the Green integrand is discontinuous there.
    """
    a = np.radians(np.concatenate([[0.0], np.cumsum(arc_degrees)]))
    ctrl, w = [], []
    for a0, a1 in zip(a[:-1], a[1:]):
        half, mid = 0.5 * (a1 - a0), 0.5 * (a0 + a1)
        ctrl += [(radius * np.cos(a0), radius * np.sin(a0)),
                 (radius / np.cos(half) * np.cos(mid), radius / np.cos(half) * np.sin(mid))]
        w += [1.0, np.cos(half)]
    ctrl.append((radius, 0.0))
    w.append(1.0)
    knots = [0, 0, 0] + [u for k in knots_inner for u in (k, k)] + [1, 1, 1]
    return BSpline(ctrl, knots, 2, weights=w)


def test_area_and_length_of_rational_bspline_with_interior_knots():
    """Quadrature panels end at the knots (``breaks()``): exact circle area and length.

    Before, 8-point panels straddling the knots made area and length 6e-5 relative off here.
    """
    c = circle_spline(1.0, [149.6, 112.2, 98.2], [0.1243, 0.7186])
    assert np.allclose(np.hypot(*c.point(np.linspace(0, 1, 1001)).T), 1.0, atol=1e-14)
    d = Domain([c])
    assert d.area == pytest.approx(np.pi, rel=1e-12)
    assert ops.arc_length(c) == pytest.approx(2 * np.pi, rel=1e-12)
    np.testing.assert_array_equal(c.breaks(), [0.1243, 0.7186])
