"""The verifier's exact encroachment test (anisomesh/verify/encroachment.py).

Hand-made meshes where a node owns a sliver of a curve edge that lies between the old sample
points (the verifier's 8 at k/9, the engine's 15 at k/9 and k/8), and a comparison of the exact
test with brute-force sampling for segments, circular and elliptical arcs under random
anisotropic metrics.
"""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from anisomesh.geometry import Bezier, BSpline, CircularArc, EllipticalArc, Segment
from anisomesh.verify import SiteIndex, verify
from anisomesh.verify.encroachment import _sampled_box, check_encroachment
from anisomesh.verify.report import Report
from anisomesh.verify.topology import build_topology

from test_verify import lattice_mesh, square

OLD_FRACTIONS = np.unique(np.concatenate([np.arange(1, 9) / 9, np.arange(1, 8) / 8]))


def _closer_at_old_samples(mesh, metric, edge):
    """Whether any node other than the ends is closer than both ends at the old fractions."""
    a, b = mesh.edges[edge]
    ta, tb = mesh.edge_params[edge]
    z = mesh.curves[mesh.edge_curve[edge]].point(ta + OLD_FRACTIONS * (tb - ta))
    M = metric(mesh.points)
    d2 = np.einsum("kqi,kij,kqj->kq", z[None] - mesh.points[:, None], M, z[None] - mesh.points[:, None])
    own = np.minimum(d2[a], d2[b])
    others = np.delete(d2, [a, b], axis=0)
    return bool(np.any(others < own * (1 - 1e-9) ** 2))


def graded(xy):
    """Isotropic metric 100 exp(-2.4 x) I: the bottom edge (0.3, 0)-(0.4, 0) has ends whose
    metrics differ by exp(-0.24), so their bisector meets it at the fraction
    1 / (1 + exp(0.12)) = 0.47, between the old samples 4/9 and 1/2."""
    xy = np.atleast_2d(xy)
    return 100.0 * np.exp(-2.4 * xy[:, 0])[:, None, None] * np.eye(2)


def _sliver_node(slack):
    """A node above the edge's tie point z* of the two ends, at metric distance (1 - slack)
    times theirs from z*: it owns a sliver of width about slack times the edge length."""
    la, lb = graded([0.3, 0.0])[0, 0, 0], graded([0.4, 0.0])[0, 0, 0]
    f = math.sqrt(lb) / (math.sqrt(la) + math.sqrt(lb))
    x = 0.3 + 0.1 * f
    return np.array([x, (1 - slack) * math.sqrt(la) * 0.1 * f / math.sqrt(graded([x, 0.0])[0, 0, 0])])


@pytest.mark.parametrize("slack", [1e-3, 1e-5])
def test_node_owning_a_sliver_between_the_old_samples_is_found(slack):
    """The old checks (8 samples k/9 in the verifier, 15 k/9 and k/8 in the engine) see no node
    closer than the ends anywhere; the exact test finds the node and the point it owns."""
    domain, curves = square()
    F = 10.0 * np.eye(2)
    base = lattice_mesh(curves, F, 10, 10)
    clean = verify(base, domain, graded, check_delaunay=False)
    assert "curves.encroached" not in clean.counts
    w = _sliver_node(slack)
    mesh = lattice_mesh(curves, F, 10, 10, interior=np.vstack([base.points[44:], [w]]))
    edge = int(np.flatnonzero((mesh.edge_curve == 0) & np.isclose(mesh.edge_params[:, 0], 0.3))[0])
    assert not _closer_at_old_samples(mesh, graded, edge)
    rep = verify(mesh, domain, graded, check_delaunay=False)
    assert rep.counts.get("curves.encroached") == 1
    fail = next(f for f in rep.failures if f.check == "curves.encroached")
    assert fail.ids[:2] == tuple(mesh.edges[edge]) and fail.ids[2] == len(mesh.points) - 1
    assert abs(fail.location[0] - w[0]) < 1e-3 and abs(fail.location[1]) < 1e-12


def test_node_just_outside_the_tie_does_not_encroach():
    """The same node moved away by 1e-6 (relative) ties with nothing: not encroached."""
    domain, curves = square()
    F = 10.0 * np.eye(2)
    base = lattice_mesh(curves, F, 10, 10)
    mesh = lattice_mesh(curves, F, 10, 10, interior=np.vstack([base.points[44:], [_sliver_node(-1e-6)]]))
    rep = verify(mesh, domain, graded, check_delaunay=False)
    assert "curves.encroached" not in rep.counts


def _single_edge_case(curve, t, sites, metrics):
    """A Topology with one curve edge from curve.point(t[0]) to curve.point(t[1]) and free
    sites (one dummy triangle holds the nodes; only the encroachment check is run)."""
    P = np.vstack([curve.point(np.asarray(t, dtype=float)), sites])
    Ms = np.asarray(metrics, dtype=float)
    mesh = SimpleNamespace(points=P, triangles=np.array([[0, 1, 2]]), edges=np.array([[0, 1]]),
                           edge_curve=np.array([0]), edge_params=np.array([t], dtype=float))
    domain = SimpleNamespace(curves=[curve], size=1.0, vertices=np.zeros((0, 2)))
    report = Report()
    topo = build_topology(mesh, domain, lambda xy: Ms, report)
    assert topo is not None, report.failures
    check_encroachment(topo, SiteIndex(topo.P, topo.M), domain, report)
    return topo, report


def _brute_force_margin(topo, curve, t, n=200001):
    """min over n curve points of (d_w^2 - d_own^2) / d_w^2 for the closest foreign site."""
    z = curve.point(np.linspace(t[0], t[1], n)[1:-1])
    D = z[None] - topo.P[:, None]
    d2 = np.einsum("kqi,kij,kqj->kq", D, topo.M, D)
    own = np.minimum(d2[0], d2[1])
    return float(np.min((d2[2:] - own) / d2[2:]))


def _random_spd(rng, n, ratio):
    th = rng.uniform(0, np.pi, n)
    lam = np.column_stack([np.ones(n), ratio ** rng.uniform(0, 1, n)]) * 10 ** rng.uniform(0, 2, (n, 1))
    R = np.stack([np.stack([np.cos(th), -np.sin(th)], 1), np.stack([np.sin(th), np.cos(th)], 1)], 1)
    return np.einsum("kij,kj,klj->kil", R, lam, R)


def _random_edge(rng, kind):
    """A random curve of ``kind`` and the parameters (t0, t1) of an edge on it, of size ~1:
    a segment, a circular or elliptical arc, a cubic Bezier or a rational cubic B-spline with
    interior knots."""
    if kind == "segment":
        return Segment(rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2)), sorted(rng.uniform(0, 1, 2))
    if kind in ("bezier", "bspline"):
        return _generic_curve(rng, kind), sorted(rng.uniform(0, 1, 2))
    t0 = rng.uniform(0, 2 * np.pi)
    if kind == "circle":
        curve = CircularArc(rng.uniform(-1, 1, 2), rng.uniform(0.2, 2), t0, t0 + 2 * np.pi)
    else:
        curve = EllipticalArc(rng.uniform(-1, 1, 2), rng.uniform(0.2, 2), rng.uniform(0.2, 2),
                              rng.uniform(0, np.pi), t0, t0 + 2 * np.pi)
    return curve, sorted(t0 + rng.uniform(0, 2 * np.pi, 2))


def _generic_curve(rng, kind):
    """A random cubic Bezier, or a rational cubic B-spline with interior knots, of size ~1."""
    ctrl = np.cumsum(rng.uniform(-0.6, 0.6, (4 if kind == "bezier" else 7, 2)), axis=0)
    if kind == "bezier":
        return Bezier(ctrl)
    knots = np.concatenate([[0.0] * 4, np.sort(rng.uniform(0.1, 0.9, 3)), [1.0] * 4])
    return BSpline(ctrl, knots, 3, weights=rng.uniform(0.5, 2.0, len(ctrl)))


def _check_agreement(kind, seed, samples, near_tie):
    """60 random edges of ``kind`` with three sites under 1:100 metrics: the verifier's test
    agrees with ``samples`` brute-force points on every edge whose sampled margin is not within
    ``near_tie`` of 0, and both verdicts occur often."""
    rng = np.random.default_rng(seed)
    agree = found = 0
    for trial in range(60):
        curve, t = _random_edge(rng, kind)
        ends = curve.point(np.asarray(t))
        span = float(np.hypot(*(ends[1] - ends[0]))) + 0.1
        sites = 0.5 * ends.sum(axis=0) + rng.normal(0, 0.6 * span, (3, 2))
        topo, rep = _single_edge_case(curve, t, sites, _random_spd(rng, 5, 100.0))
        margin = _brute_force_margin(topo, curve, t, n=samples)
        hit = "curves.encroached" in rep.counts
        if abs(margin) < near_tie:
            continue
        assert hit == (margin < 0), (trial, margin)
        agree += 1
        found += hit
    assert agree > 50 and 5 < found < agree - 5


@pytest.mark.parametrize("kind", ["segment", "circle", "ellipse"])
def test_exact_encroachment_matches_dense_sampling(kind):
    """Segments and arcs: the exact test agrees with 200k samples away from near-ties."""
    _check_agreement(kind, {"segment": 1, "circle": 2, "ellipse": 3}[kind], 200001, 1e-6)


def test_circular_arc_sliver_between_the_old_samples():
    """Quarter circle r = 1 from 0 to pi/2, metrics I at its start and 0.8 I at its end: the ends
    tie at an angle t* off the old fractions; a site (metric I) on the ray at t* just closer to
    z(t*) than both ends owns a sliver there that no old sample sees."""
    from scipy.optimize import brentq
    curve = CircularArc((0.0, 0.0), 1.0, 0.0, 2 * math.pi)
    t = (0.0, math.pi / 2)
    ends = curve.point(np.asarray(t))
    la, lb = 1.0, 0.8
    tie = brentq(lambda s: la * np.sum((curve.point(s) - ends[0]) ** 2) - lb * np.sum((curve.point(s) - ends[1]) ** 2),
                 *t)
    frac = (tie - t[0]) / (t[1] - t[0])
    assert np.min(np.abs(OLD_FRACTIONS - frac)) > 0.01
    zt = curve.point(tie)
    w = zt * (1 + 0.999 * math.sqrt(la) * math.hypot(*(zt - ends[0])))
    topo, rep = _single_edge_case(curve, t, w[None], [np.eye(2), lb * np.eye(2), np.eye(2)])
    z = curve.point(t[0] + OLD_FRACTIONS * (t[1] - t[0]))
    own = np.minimum(la * np.sum((z - ends[0]) ** 2, axis=1), lb * np.sum((z - ends[1]) ** 2, axis=1))
    assert np.all(np.sum((z - w) ** 2, axis=1) >= own)
    assert rep.counts.get("curves.encroached") == 1
    loc = next(f for f in rep.failures if f.check == "curves.encroached").location
    assert abs(math.atan2(loc[1], loc[0]) - tie) < 1e-2


def _inside_box(z, box):
    """Whether the points z (n, 2) lie in the parallelogram of the four corners box (4, 2),
    corners ordered (lo u, lo v), (lo u, hi v), (hi u, lo v), (hi u, hi v)."""
    o, e1, e2 = box[0], box[2] - box[0], box[1] - box[0]
    A = np.column_stack([e1, e2])
    st = np.linalg.solve(A, (z - o).T)
    return bool(np.all((st > -1e-9) & (st < 1 + 1e-9)))


@pytest.mark.parametrize("kind", ["bezier", "bspline"])
def test_sampled_box_holds_the_curve_piece_and_is_thin(kind):
    """The generic curves' box holds 20,001 points of each random piece, and for a short piece
    of a smooth curve it is far thinner across than the piece is long (the square of the edge's
    length it replaces made thin-layer meshes test 50 times more candidates)."""
    rng = np.random.default_rng({"bezier": 7, "bspline": 8}[kind])
    for _ in range(40):
        curve = _generic_curve(rng, kind)
        ta, tb = np.sort(rng.uniform(0.0, 1.0, 2))
        if kind == "bspline" and rng.uniform() < 0.3:
            tb = min(1.0, ta + 0.02)
        box = _sampled_box(curve, np.array([ta]), np.array([tb]))[0]
        z = curve.point(np.linspace(ta, tb, 20001))
        assert _inside_box(z, box), (ta, tb)
        if tb - ta <= 0.02:
            length = float(np.sum(np.hypot(*np.diff(z, axis=0).T)))
            width = float(np.hypot(*(box[1] - box[0])))
            assert width < 0.05 * length + 1e-12, (width, length)


@pytest.mark.parametrize("kind", ["bezier", "bspline"])
def test_generic_encroachment_matches_dense_sampling(kind):
    """Beziers and rational B-splines: the sampled generic test (its box hull, its samples and
    golden-section refinement) agrees with 20k samples away from near-ties."""
    _check_agreement(kind, {"bezier": 4, "bspline": 5}[kind], 20001, 1e-4)
