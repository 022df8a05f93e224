"""The engine's encroachment predicate (voronoi/encroachment.py) on constructed cases: ties,
slivers between any fixed samples, segments, circular and elliptical arcs, other curves, and
agreement with dense brute force."""
import math

import numpy as np
import pytest

from anisomesh.geometry import Bezier, CircularArc, Segment
from anisomesh.geometry.curves import EllipticalArc
from anisomesh.voronoi import encroachment as en
from anisomesh.voronoi.predicates import dist2

I2 = np.eye(2)


def _one(curve, ta, tb, pw, Mw=I2, Ma=I2, Mb=I2):
    """Does a site at pw encroach the edge of ``curve`` between ta and tb (ends on the curve)?"""
    pa, pb = (np.asarray(curve.point(np.array([t])), dtype=float).reshape(1, 2) for t in (ta, tb))
    return bool(en.encroached(curve, np.array([ta]), np.array([tb]), pa, np.asarray(Ma)[None], pb,
                              np.asarray(Mb)[None], np.asarray(pw, dtype=float)[None], np.asarray(Mw)[None])[0])


def _brute(curve, ta, tb, pa, Ma, pb, Mb, pw, Mw, n=20001):
    """Least excess (d_w^2 - KAPPA min(d_a^2, d_b^2)) / d_w^2 over n points of each edge."""
    t = ta[:, None] + (tb - ta)[:, None] * np.linspace(0.0, 1.0, n)
    z = np.asarray(curve.point(t.ravel()), dtype=float).reshape(len(ta), n, 2)
    dw = dist2(z, pw[:, None], Mw[:, None])
    own = np.minimum(dist2(z, pa[:, None], Ma[:, None]), dist2(z, pb[:, None], Mb[:, None]))
    return ((dw - en.KAPPA * own) / dw).min(axis=1)


def test_segment_tie_is_no_encroachment_and_a_closer_site_is():
    """Edge (0,0)-(4,0): a site 2 above the middle is exactly as far from it as the ends are
    (the cell boundary touches the edge: a tie); 1e-7 closer, it owns a sliver."""
    seg = Segment((0.0, 0.0), (4.0, 0.0))
    assert not _one(seg, 0.0, 1.0, (2.0, 2.0))
    assert _one(seg, 0.0, 1.0, (2.0, 2.0 - 1e-7))
    assert not _one(seg, 0.0, 1.0, (2.0, 2.0 + 1e-7))
    # the tie rule is relative to the squared distance: 0.3e-9 closer is still a tie
    assert not _one(seg, 0.0, 1.0, (2.0, 2.0 * math.sqrt(1.0 - 0.3e-9)))
    assert _one(seg, 0.0, 1.0, (2.0, 2.0 * math.sqrt(1.0 - 3e-9)))


def test_segment_sliver_between_fixed_samples_is_found():
    """A site with a tensor fine along the edge (size 0.1 along, 1 across) above the fraction
    0.526 owns only the parameters 0.5163-0.5261 of the unit edge: none of the 15 points the
    engine used to test (k/9 and k/8) lies there, and dense brute force agrees with the
    predicate; 2% farther away, it owns nothing."""
    seg = Segment((0.0, 0.0), (1.0, 0.0))
    Mw = np.diag([100.0, 1.0])
    own = 1.0 - 0.526
    old = np.unique(np.r_[np.arange(1, 9) / 9.0, np.arange(1, 8) / 8.0])
    for factor, expected in ((1.0 - 5e-4, True), (1.02, False)):
        pw = np.array([0.526, own * math.sqrt(factor)])
        assert _one(seg, 0.0, 1.0, pw, Mw=Mw) is expected
        args = (np.zeros(1), np.ones(1), np.zeros((1, 2)), I2[None], np.array([[1.0, 0.0]]), I2[None],
                pw[None], Mw[None])
        assert bool(_brute(seg, *args, n=200001)[0] < 0) is expected
        z = np.column_stack([old, np.zeros_like(old)])
        assert (dist2(z, pw, Mw) >= np.minimum(old, 1 - old) ** 2).all()     # no old sample owned


def test_circular_arc_tie_and_sliver():
    """Unit circle, edge between the angles -0.3 and 0.3: both ends are 2 sin 0.15 from the
    arc's middle.  A site that far outside the middle, on the bisector, ties there (elsewhere
    it is farther and the ends nearer): no encroachment; slightly nearer, outside or inside
    the circle, it encroaches.  The centre, 1 from every point of the arc, does not."""
    arc = CircularArc((0.0, 0.0), 1.0, -math.pi, math.pi)
    half = 2.0 * math.sin(0.15)
    assert not _one(arc, -0.3, 0.3, (1.0 + half, 0.0))
    assert _one(arc, -0.3, 0.3, (1.0 + half * (1 - 1e-6), 0.0))
    assert _one(arc, -0.3, 0.3, (1.0 - half * (1 - 1e-6), 0.0))
    # a site far above the chord's line but off the arc: no encroachment
    assert not _one(arc, -0.3, 0.3, (0.0, 0.0))


def test_arc_sliver_that_a_chord_test_would_miss():
    """A site just outside a long arc, near its middle: it owns a sliver of the arc, while
    its distance to the chord is far larger than to the ends."""
    arc = CircularArc((0.0, 0.0), 1.0, 0.0, 2 * math.pi)
    ta, tb = 0.0, 1.2
    end_gap = 2.0 * math.sin(0.3)           # from the arc's middle to either end
    pw = (1.0 + 0.999 * end_gap) * np.array([math.cos(0.6), math.sin(0.6)])
    assert _one(arc, ta, tb, pw)
    pw = (1.0 + 1.001 * end_gap) * np.array([math.cos(0.6), math.sin(0.6)])
    assert not _one(arc, ta, tb, pw)


@pytest.mark.parametrize("curve", [
    Segment((0.0, 0.0), (1.0, 0.3)),
    CircularArc((0.0, 0.0), 1.0, 0.0, 2.0),
    EllipticalArc((0.2, 0.1), 1.5, 0.4, 0.7, -1.0, 1.5),
    Bezier([(0.0, 0.0), (0.3, 0.5), (0.8, -0.4), (1.0, 0.2)]),
], ids=["segment", "circular", "elliptical", "bezier"])
def test_predicate_agrees_with_dense_brute_force(curve):
    """Random edges, anisotropic tensors (up to 7:1) and sites about the edge: the predicate
    says encroached exactly where 4,001 points per edge find a point the site owns, except
    where the brute force's least excess is within 1e-4 of a tie (it samples)."""
    rng = np.random.default_rng(3)
    k = 300

    def tensors():
        th = rng.uniform(0, np.pi, k)
        h1 = np.exp(rng.uniform(-1, 1, k))
        h2 = h1 * np.exp(rng.uniform(-2, 0, k))
        c, s = np.cos(th), np.sin(th)
        R = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
        D = np.zeros((k, 2, 2))
        D[:, 0, 0], D[:, 1, 1] = 1 / h1 ** 2, 1 / h2 ** 2
        return R @ D @ np.swapaxes(R, 1, 2)

    t = np.sort(rng.uniform(curve.t0, curve.t1, (k, 2)), axis=1)
    t = t[t[:, 1] - t[:, 0] > 1e-2]
    k = len(t)
    ta, tb = t[:, 0], t[:, 1]
    pa, pb = (np.asarray(curve.point(x), dtype=float) for x in (ta, tb))
    scale = np.hypot(*(pb - pa).T)[:, None]
    pw = np.asarray(curve.point(0.5 * (ta + tb)), dtype=float) + rng.normal(size=(k, 2)) * 0.6 * scale
    Ma, Mb, Mw = tensors(), tensors(), tensors()
    got = en.encroached(curve, ta, tb, pa, Ma, pb, Mb, pw, Mw)
    h = _brute(curve, ta, tb, pa, Ma, pb, Mb, pw, Mw, n=4001)
    clear = np.abs(h) > 1e-4
    assert 0.2 < got.mean() < 0.8                       # both answers occur
    assert np.array_equal(got[clear], h[clear] < 0)
    if en.exact(curve):
        # the exact path's least excess is no larger than the sampled one
        S, MS = np.stack([pw, pa, pb]), np.stack([Mw, Ma, Mb])
        _, worst = en.worst_point(curve, ta, tb, S, MS)
        assert (np.sign(worst[clear]) == np.sign(h[clear])).all()


def test_the_filter_never_drops_an_encroaching_site():
    """Sites far from the edge are rejected by the disk bound; the ones it keeps include every
    encroaching site (it is sound: brute force on the rejected ones finds none)."""
    rng = np.random.default_rng(5)
    arc = CircularArc((0.0, 0.0), 1.0, 0.0, 2 * math.pi)
    k = 500
    ta = np.full(k, 0.2)
    tb = np.full(k, 0.5)
    pa, pb = (np.asarray(arc.point(x), dtype=float) for x in (ta, tb))
    pw = rng.uniform(-2, 2, (k, 2))
    M = np.tile(np.diag([1.0, 9.0]), (k, 1, 1))
    S, MS = np.stack([pw, pa, pb]), np.stack([M, M, M])
    kept = en._may_encroach(arc, ta, tb, S, MS)
    assert 0 < kept.sum() < k
    off = ~kept
    h = _brute(arc, ta[off], tb[off], pa[off], M[off], pb[off], M[off], pw[off], M[off], n=2001)
    assert (h > 0).all()


def test_generic_curves_are_certified_to_the_stated_bound():
    """On a Bezier the adaptive test finds a sliver of relative width 1e-4 that no uniform
    sample of 64 points would hit, and passes a site just outside the tie."""
    bez = Bezier([(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (3.0, 0.0)])       # a straight cubic
    assert not en.exact(bez)
    # the middle of the edge is at x = 1.5, 1.5 from both ends; a site 1.5 above it ties
    assert not _one(bez, 0.0, 1.0, (1.5, 1.5 * (1 + 1e-6)))
    assert _one(bez, 0.0, 1.0, (1.5, 1.5 * (1 - 1e-6)))
    # finer end metric at b: the tie point moves to 1.5 / 1.2 ... off every uniform sample
    Mb = 1.2 ** 2 * I2
    x = 3.0 * 0.5004321
    own = min(x, 1.2 * (3.0 - x))
    assert _one(bez, 0.0, 1.0, (x, own * (1 - 1e-5)), Mb=Mb)
