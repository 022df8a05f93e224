"""The curve-edge registry (voronoi/curve_edges.py): split bookkeeping, guard samples, the
encroachment test it delegates, split points."""
import math

import numpy as np
import pytest

from anisomesh.geometry import CircularArc, Segment, ops
from anisomesh.voronoi.curve_edges import (CURVE_SAMPLES, CurveEdge, CurveEdgeRegistry, equidistant_newton, key,
                                         sides_on)
from anisomesh.voronoi.predicates import dist2


def _registry(apexes=()):
    """Curve 0: the segment (0, 0) -> (4, 0), one edge between sites 0 and 1."""
    curves = [Segment((0.0, 0.0), (4.0, 0.0))]
    reg = CurveEdgeRegistry(curves, apexes)
    c = curves[0]
    t0, t1 = float(c.t0), float(c.t1)
    reg.add(CurveEdge(0, 0, 0, 1, t0, t1))
    P = np.array([c.point(t0), c.point(t1)], dtype=float).reshape(2, 2)
    return reg, P, np.tile(np.eye(2), (2, 1, 1))


def test_key_is_the_ordered_pair():
    assert key(5, 2) == key(2, 5) == (2, 5)


def test_split_replaces_the_edge_by_its_halves_and_clears_its_encroachment():
    reg, _, _ = _registry()
    e = reg[(0, 1)]
    tm = 0.5 * (e.ta + e.tb)
    reg.encroached.add((0, 1))
    left, right = reg.split((0, 1), 7, tm)
    assert (0, 1) not in reg and len(reg) == 2
    assert reg[(0, 7)] is left and reg[(1, 7)] is right
    assert (left.a, left.b, left.ta, left.tb) == (0, 7, e.ta, tm)
    assert (right.a, right.b, right.ta, right.tb) == (7, 1, tm, e.tb)
    assert left.curve == right.curve == 0 and left.piece == right.piece == 0
    assert not reg.encroached
    # the halves split again, and a stale encroached key is pruned
    reg.split((0, 7), 8, 0.5 * (e.ta + tm))
    assert sorted(reg.keys()) == [(0, 8), (1, 7), (7, 8)]
    reg.encroached.update({(0, 7), (1, 7)})
    reg.prune_encroached()
    assert reg.encroached == {(1, 7)}
    reg.refused((1, 7), "cavity not star-shaped")
    assert reg.refusals == {(1, 7): "cavity not star-shaped"}


def test_guard_samples_and_their_radii():
    reg, P, M = _registry()
    z, own = reg.guard_samples(list(reg.values()), P, M)
    assert len(z) == len(CURVE_SAMPLES) == 15
    assert np.allclose(z[:, 0], 4.0 * CURVE_SAMPLES) and np.allclose(z[:, 1], 0.0)
    assert np.allclose(own, np.minimum(z[:, 0], 4.0 - z[:, 0]) ** 2)
    assert reg.guard_samples([], P, M)[0].shape == (0, 2)


def test_split_point_is_equidistant_in_the_end_metrics():
    """A finer metric at site 1 pulls the split point towards it: d_0 = d_1 at the point."""
    reg, P, M = _registry()
    M = M.copy()
    M[1] *= 9.0
    t, z = reg.split_point(reg[(0, 1)], P, M)
    assert z[0] == pytest.approx(3.0) and z[1] == pytest.approx(0.0)   # 3 = 3 * (4 - 3)
    pts = reg.equidistant_points([reg[(0, 1)]], P, M)
    assert np.allclose(pts, [[3.0, 0.0]], atol=1e-9)


def test_equidistant_points_are_kept_per_edge_and_do_not_depend_on_the_batch():
    """Each edge is bisected once: asked again, alone or among new edges, it gives the same
    bits as a fresh registry that bisects it in another batch."""
    reg, P, M = _registry()
    M = M.copy()
    M[1] *= 9.0
    e = reg[(0, 1)]
    first = reg.equidistant_points([e], P, M)
    left, right = CurveEdge(0, 0, 0, 1, e.ta, 0.5 * (e.ta + e.tb)), CurveEdge(0, 0, 0, 1, 0.5 * (e.ta + e.tb), e.tb)
    both = reg.equidistant_points([left, e, right], P, M)
    assert both[1].tobytes() == first[0].tobytes() and len(reg._equidistant) == 3
    fresh, _, _ = _registry()
    alone = fresh.equidistant_points([right, left], P, M)
    assert alone[::-1].tobytes() == both[[0, 2]].tobytes()


def test_split_point_near_an_apex_is_on_a_power_of_two_shell():
    """Site 0 is an apex: the edge of metric length 4 is split at radius 2 = 2^round(log2 2)."""
    reg, P, M = _registry(apexes=[0])
    t, z = reg.split_point(reg[(0, 1)], P, M)
    assert math.hypot(*z) == pytest.approx(2.0, abs=1e-12)
    # no apex at either end: no shell
    assert CurveEdgeRegistry(reg.curves).shell_parameter(reg[(0, 1)], P, M) is None
    # an edge of metric length 8 (a metric twice as fine): radius 2^round(log2 4) = 4, which
    # is 2 in the plane
    t, z = reg.split_point(reg[(0, 1)], P, 4.0 * M)
    assert math.hypot(*z) == pytest.approx(2.0, abs=1e-12)
    # metric length 12: 2^round(log2 6) = 8 is clamped to 2L/3 = 8, 8/12 of the way along
    t, z = reg.split_point(reg[(0, 1)], P, 9.0 * M)
    assert math.hypot(*z) == pytest.approx(4.0 * 8.0 / 12.0, abs=1e-12)


def test_encroaches_is_the_exact_predicate_with_one_tie_rule():
    """Edge (0,0)-(4,0): a site 0.5 above the middle encroaches it, one 3 above does not.  A
    site 2 above the middle is exactly as far from the middle as the ends are (a tie, no
    encroachment); 1e-7 closer it owns a sliver around the middle and encroaches, whether it
    is a site already or a point about to be inserted (one rule)."""
    reg, P, M = _registry()
    e = reg[(0, 1)]
    I2 = np.eye(2)
    assert reg.encroaches(e, np.array([2.0, 0.5]), I2, P, M)
    assert not reg.encroaches(e, np.array([2.0, 3.0]), I2, P, M)
    assert not reg.encroaches(e, np.array([2.0, 2.0]), I2, P, M)
    assert reg.encroaches(e, np.array([2.0, 2.0 - 1e-7]), I2, P, M)
    # the batch form answers the same, edge by edge
    q = np.array([[2.0, 0.5], [2.0, 3.0], [2.0, 2.0], [2.0, 2.0 - 1e-7]])
    hit = reg.encroached_by([e] * 4, q, np.tile(I2, (4, 1, 1)), P, M)
    assert hit.tolist() == [True, False, False, True]


def test_split_point_of_an_arc_edge_is_on_the_exact_curve_and_equidistant():
    """On a circular arc with a finer metric at one end, the split point lies on the circle
    (to rounding) and at equal metric distance from the ends, each in its own metric."""
    from anisomesh.geometry import CircularArc

    arc = CircularArc((1.0, -2.0), 3.0, 0.0, math.pi)
    reg = CurveEdgeRegistry([arc])
    reg.add(CurveEdge(0, 0, 0, 1, 0.2, 1.1))
    P = np.asarray(arc.point(np.array([0.2, 1.1])), dtype=float)
    M = np.stack([np.diag([1.0, 4.0]), np.diag([9.0, 2.0])])
    t, z = reg.split_point(reg[(0, 1)], P, M)
    assert 0.2 < t < 1.1
    assert np.hypot(*(z - arc.center)) == pytest.approx(3.0, rel=1e-15, abs=1e-14)
    d = [float((z - P[i]) @ M[i] @ (z - P[i])) for i in (0, 1)]
    assert d[0] == pytest.approx(d[1], rel=1e-9)


class _Counted:
    """A curve that counts its ``point`` calls."""

    def __init__(self, curve):
        self.curve, self.calls = curve, 0
        self.t0, self.t1 = curve.t0, curve.t1

    def point(self, t):
        self.calls += 1
        return self.curve.point(t)

    def derivative(self, t):
        return self.curve.derivative(t)


@pytest.mark.parametrize("curve", [Segment((0.3, -0.2), (2.1, 0.7)), CircularArc((0.1, 0.2), 1.3, -0.4, 2.9)],
                         ids=["segment", "arc"])
def test_equidistant_newton_finds_the_root_in_a_few_steps(curve):
    """2000 short edges with different end metrics: d_a = d_b at each point (the root that
    brentq finds on the exact curve), in a few evaluation rounds (the 60 rounds of the
    bisection it replaces, or of a Newton step hopping between two bracket ends, fail)."""
    rng = np.random.default_rng(3)
    ts = np.sort(rng.uniform(curve.t0, curve.t1, 2001))
    ta, tb = ts[:-1], ts[1:]
    pa, pb = curve.point(ta), curve.point(tb)
    L = rng.uniform(0.5, 2.0, (len(ta), 2, 2))
    Ma = np.einsum("nij,nkj->nik", L, L) + 50.0 * np.eye(2)
    Mb = Ma * rng.uniform(0.5, 2.0, len(ta))[:, None, None]
    counted = _Counted(curve)
    z = equidistant_newton(counted, ta, tb, pa, Ma, pb, Mb)
    assert counted.calls <= 16
    da, db = dist2(z, pa, Ma), dist2(z, pb, Mb)
    assert np.allclose(da, db, rtol=1e-6, atol=0)      # short edges: d^2 from differences of ~1
    for k in (0, 777, 1999):
        t = ops.equidistant_parameter(curve, ta[k], tb[k], pa[k], Ma[k], pb[k], Mb[k])
        assert np.allclose(z[k], curve.point(t), rtol=0, atol=1e-13)


def test_sides_on_finds_every_side_of_the_live_triangles_that_is_a_key():
    """Against a scan of every live triangle's sides: two triangles share edge (1, 2), a
    dead triangle's side does not count, an absent key is not found."""
    T = np.array([[0, 1, 2], [2, 1, 3], [3, 4, 2], [5, 6, 7]])
    live = np.array([0, 1, 2])
    keys = [(1, 2), (2, 4), (5, 6), (0, 3), (0, 1)]
    t, i, found = sides_on(T, live, keys)
    want = {(int(r), k) for r in live for k in range(3)
            if key(int(T[r, (k + 1) % 3]), int(T[r, (k + 2) % 3])) in keys}
    assert set(zip(t.tolist(), i.tolist())) == want and len(t) == len(want) == 4
    assert found.tolist() == [True, True, False, False, True]
