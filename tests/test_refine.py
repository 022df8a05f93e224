"""The refiner (voronoi/refine.py): its phases, the insertion outcomes and policy, regions,
and the progress safeguards of the refinement loop."""
import math

import numpy as np
import pytest

import anisomesh
from anisomesh import examples
from anisomesh import metric as am
from anisomesh.geometry import Domain, Segment
from anisomesh.metric import graded
from anisomesh.verify import verify
from anisomesh.voronoi import regions
from anisomesh.voronoi.refine import Phase, RefineOptions, Refiner


def test_refinement_does_not_stop_while_refused_violators_remain():
    """Violators refused once stay in the loop: when nothing else is left they get another
    try (before, they were skipped for good and the global checks kept finding them)."""
    domain, raw = examples.shock(scale=2)          # 16 violators after seeding
    field = graded(raw, 1.3, domain.bbox)
    ref = Refiner(domain, field, RefineOptions())
    ref.seed()
    ref.recover_curves()
    ref.evaluate_pending()
    live = ref.tri.live_ids()
    bad = live[ref.tri.flags[live] != 0]
    assert len(bad) > 10
    ref.refused.update(int(t) for t in bad)       # as if their first insertion had been refused
    ref.refine()
    live = ref.tri.live_ids()
    assert not (ref.tri.flags[live] != 0).any()
    assert ref.stats["inserted"] > 0


@pytest.fixture(scope="module")
def turning_meshes():
    """A metric turning around a centre (22:1) at 25 degrees, at three scales, meshed as
    ``generate`` does and with the grid gradation alone (no bound along the long directions,
    :mod:`anisomesh.metric.turning`: the field then turns fast between vertices, which is
    what takes the refiner down its rarer paths): (bounded, spared splits, report) per mesh."""
    from anisomesh.metric import turning
    w = 1.873
    d = Domain([Segment((0, 0), (w, 0)), Segment((w, 0), (w, 1)), Segment((w, 1), (0, 1)), Segment((0, 1), (0, 0))])
    out = []
    for scale in (5.5, 4.0, 3.5):
        def sizes(x, y, scale=scale):
            return (np.full_like(x, 0.08 * scale), np.full_like(x, 0.00367 * scale),
                    np.arctan2(y - 0.578, x - 0.747) + math.pi / 2)
        metric = am.from_sizes(sizes, h_min=0.00367 * scale, h_max=0.08 * scale)
        for bounded in (True, False):
            with pytest.MonkeyPatch.context() as mp:
                if not bounded:
                    mp.setattr(turning, "bound_turning", lambda field, regions=None: field)
                mesh = anisomesh.generate(d, metric, min_angle=25.0)
            out.append((bounded, mesh.stats["spared_splits"], verify(mesh, d, mesh.metric, min_angle=25.0)))
    return out


@pytest.mark.slow
def test_a_short_curve_edge_spared_by_a_violator_is_split_when_its_centroid_fails_too(turning_meshes):
    """Some violators lie beyond curve edges already too short to split, and their centroids
    cannot go in either; the edge is split after all, and the meshes pass the verifier
    (encroachment too: the test below).  Which violators meet that is chaotic, so three
    scales are run and the path must be taken in at least one of the grid-graded meshes
    (the bound along the long directions smooths the field so that none of the bounded
    ones needs it)."""
    for _, _, report in turning_meshes:
        assert report.ok, str(report)
    assert sum(spared for bounded, spared, _ in turning_meshes if not bounded) > 0


@pytest.mark.slow
def test_turning_metric_meshes_are_not_encroached(turning_meshes):
    """The exact encroachment test on the three meshes of the turning metric.  With 15
    sample points per curve edge, nodes owned 0.5-3.4% of 7 curve edges between the samples
    (relative excess down to -5.5%, confirmed by 2e6-point brute force); the engine's exact
    predicate (issue 13) leaves none."""
    for _, _, report in turning_meshes:
        assert "curves.encroached" not in report.counts, str(report)


def _square_with_hole_refiner():
    """A refiner on a square with a square hole, its curves recovered (no refinement)."""
    from anisomesh.geometry import Domain, Segment

    def loop(*p):
        return [Segment(p[k], p[(k + 1) % len(p)]) for k in range(len(p))]
    d = Domain(loop((0, 0), (1, 0), (1, 1), (0, 1)) + loop((0.4, 0.4), (0.6, 0.4), (0.6, 0.6), (0.4, 0.6)))
    ref = Refiner(d, am.constant(0.1, 0.1), RefineOptions())
    ref.seed()
    ref._recover_edges()
    return ref


def test_regions_label_the_domain_and_drop_the_hole_and_the_frame():
    """Flood fill: the frame's triangles and the hole's are outside (-1) and dropped; what is
    left is region 0, with the domain's area (Green's theorem)."""
    ref = _square_with_hole_refiner()
    tri = ref.tri
    before = regions.classify(tri, ref.edges, ref.domain)
    live = tri.live_ids()
    assert set(before[live].tolist()) == {-1, 0}
    regions.drop_outside(tri, ref.edges, ref.domain)
    live = tri.live_ids()
    assert (regions.classify(tri, ref.edges, ref.domain)[live] == 0).all()
    a, b, c = (tri.P[tri.T[live, i]] for i in range(3))
    area = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    assert area.sum() == pytest.approx(1.0 - 0.04, rel=1e-12)
    # no link leads to a dead triangle, and every site of a live triangle has a live one
    nb = tri.N[live]
    assert tri.alive[nb[nb >= 0]].all()
    assert tri.alive[tri.vert_tri[np.unique(tri.T[live])]].all()


def test_regions_refuse_a_component_whose_curve_sides_name_two_regions():
    """A curve edge read the wrong way round (its ends swapped) names, for the triangles on
    its left, the region on its right: the component then has sides naming the domain and
    the outside, which classify reports with the edge's curve."""
    from anisomesh.errors import RefinementError
    from anisomesh.voronoi.curve_edges import CurveEdge

    ref = _square_with_hole_refiner()
    k, e = next(iter(ref.edges.items()))
    ref.edges.edges[k] = CurveEdge(e.curve, e.piece, e.b, e.a, e.ta, e.tb)
    with pytest.raises(RefinementError, match=f"inconsistent region labels around curve {e.curve}$"):
        regions.classify(ref.tri, ref.edges, ref.domain)


def test_the_phases_run_once_each_in_order():
    ref = Refiner(*examples.uniform_iso(scale=0.5), RefineOptions())
    with pytest.raises(RuntimeError, match="needs phase SEEDED, not NEW"):
        ref.recover_curves()
    ref.seed()
    with pytest.raises(RuntimeError, match="needs phase RECOVERED"):
        ref.refine()
    with pytest.raises(RuntimeError, match="needs phase NEW"):
        ref.seed()
    ref.recover_curves()
    ref.refine()
    assert ref.phase is Phase.REFINED and len(ref.result().triangles) > 0


def _evaluated_refiner():
    """The square-with-hole refiner with the outside dropped and every triangle evaluated."""
    ref = _square_with_hole_refiner()
    regions.drop_outside(ref.tri, ref.edges, ref.domain)
    ref.evaluate_pending()
    return ref


def _interior_triangle(ref):
    """A live triangle away from the curves whose neighbours all have Voronoi vertices."""
    tri = ref.tri
    for t in tri.live_ids():
        t = int(t)
        nb = tri.N[t]
        if (nb >= 0).all() and not tri.C[t].any() and (tri.vstate[nb] == 1).all() and not tri.C[nb].any():
            c = tri.P[tri.T[t]].mean(axis=0)
            if 0.15 < abs(c - 0.5).max() < 0.35:
                return t, c
    raise AssertionError("no interior triangle")


def test_insertion_outcomes_done_then_deferred_then_refused():
    """A centroid goes in (DONE); a point next to it, before the new triangles are evaluated,
    waits (DEFERRED); once they are, a point on top of the new site cannot go in (REFUSED)."""
    from anisomesh.voronoi.refine import Outcome
    ref = _evaluated_refiner()
    tri = ref.tri
    t, c = _interior_triangle(ref)
    n0 = tri.n
    assert ref._try_insert(t, c, ref._metric(c)[0], home=None, grow=True) == (Outcome.DONE, None)
    assert tri.n == n0 + 1 and ref.stats["inserted"] == 1 and ref.site_curve[-1] == -1
    new = [u for u in tri.pending if tri.alive[u]]
    q = c + 1e-3
    assert ref._try_insert(new[0], q, ref._metric(q)[0], home=None, grow=True) == (Outcome.DEFERRED, None)
    ref.evaluate_pending()
    near = tri.P[n0] + 1e-9
    home = next(u for u in tri.live_ids() if n0 in tri.T[u])
    assert ref._try_insert(int(home), near, ref._metric(near)[0], home=int(home), grow=False) == (Outcome.REFUSED, None)
    assert tri.n == n0 + 1


def _near_site_point(ref, units: float):
    """An interior triangle ``t``, and a point ``units`` metric units (its first vertex's
    metric) from that vertex toward the centroid."""
    tri = ref.tri
    t, c = _interior_triangle(ref)
    v = int(tri.T[t, 0])
    e = c - tri.P[v]
    return t, tri.P[v] + units * e / np.sqrt(e @ tri.M[v] @ e)


@pytest.mark.parametrize("flags, units, outcome", [("NONLOCAL", 0.6, "REFUSED"), ("POOR", 0.6, "DONE"),
                                                   ("NONLOCAL", 1.6, "DONE")])
def test_a_nonlocal_violators_point_next_to_a_site_is_refused(flags, units, outcome):
    """A NONLOCAL violator's point (not a vertex of the diagram) closer than
    NONLOCAL_SEPARATION metric units to a site of its cavity is refused, so the caller tries
    the centroid; a poor violator's point there, or a NONLOCAL one a little farther, goes in."""
    from anisomesh.voronoi import criteria
    from anisomesh.voronoi.refine import NONLOCAL_SEPARATION, Outcome
    ref = _evaluated_refiner()
    t, q = _near_site_point(ref, units * NONLOCAL_SEPARATION)
    ref.tri.flags[t] = getattr(criteria, flags)
    n0 = ref.tri.n
    assert ref._try_insert(t, q, ref._metric(q)[0], home=None, grow=True) == (Outcome[outcome], None)
    assert ref.tri.n == n0 + (outcome == "DONE")


def test_a_point_behind_a_curve_edge_splits_it_once_per_violator_or_spares_it_when_short(monkeypatch):
    """From a triangle on the hole's edge, a point inside the hole is blocked by the curve
    edge: it is split (DONE), once only for that violator (then REFUSED); an edge shorter
    than BLOCKED_SPLIT_MIN is SPARED, and insert_violator falls back to the centroid, which
    makes progress, so the short edge is not split after all."""
    from anisomesh.voronoi import refine
    from anisomesh.voronoi.refine import Outcome
    ref = _evaluated_refiner()
    tri = ref.tri

    def on_hole_edge():
        for t in tri.live_ids():
            for i in range(3):
                a, b = int(tri.T[t, (i + 1) % 3]), int(tri.T[t, (i + 2) % 3])
                m = 0.5 * (tri.P[a] + tri.P[b])
                if tri.C[t, i] and abs(m - 0.5).max() < 0.11:
                    return int(t), m + 0.5 * (np.array([0.5, 0.5]) - m)   # halfway to the centre
        raise AssertionError("no triangle on the hole")

    t, q = on_hole_edge()
    splits = ref.stats["curve_splits"]
    assert ref._try_insert(t, q, ref._metric(q)[0], home=None, grow=True) == (Outcome.DONE, None)
    assert ref.stats["curve_splits"] == splits + 1 and t in ref.blocked_once
    ref.flip_pass()
    t, q = on_hole_edge()
    ref.blocked_once.add(t)
    assert ref._try_insert(t, q, ref._metric(q)[0], home=None, grow=True) == (Outcome.REFUSED, None)
    ref.blocked_once.discard(t)
    monkeypatch.setattr(refine, "BLOCKED_SPLIT_MIN", 100.0)
    outcome, spared = ref._try_insert(t, q, ref._metric(q)[0], home=None, grow=True)
    assert outcome is Outcome.SPARED and spared in ref.edges
    n0 = tri.n
    # the centroid goes in (or the curve edge its cell would reach is split): one new site,
    # and the spared edge is not split after all
    assert ref.insert_violator(t, q, ref._metric(q)[0]) is Outcome.DONE
    assert tri.n == n0 + 1 and ref.stats["spared_splits"] == 0


@pytest.mark.parametrize("attempts, outcome, spared_splits, refused", [
    ([("SPARED", True), ("REFUSED", False)], "DONE", 1, False),     # the short edge after all
    ([("REFUSED", False), ("SPARED", True)], "REFUSED", 0, True),   # only the first attempt's edge
    ([("REFUSED", False), ("DONE", False)], "DONE", 0, False),      # the centroid went in
    ([("DEFERRED", False)], "DEFERRED", 0, False),                  # waits, no fallback
    ([("FAILED_SPLIT", False)], "FAILED_SPLIT", 0, False),
])
def test_insert_violator_policy(monkeypatch, attempts, outcome, spared_splits, refused):
    """How insert_violator combines the attempts: the point, then its centroid, then the edge
    the point was spared from splitting; a violator none of them helps is refused."""
    from anisomesh.voronoi.refine import Outcome
    ref = _evaluated_refiner()
    t, _ = _interior_triangle(ref)
    k = next(iter(ref.edges.keys()))
    answers = iter([(Outcome[name], k if with_key else None) for name, with_key in attempts])
    monkeypatch.setattr(ref, "_try_insert", lambda *args, **kw: next(answers))
    q = ref.tri.V[t]
    assert ref.insert_violator(t, q, ref._metric(q)[0]) is Outcome[outcome]
    assert ref.stats["spared_splits"] == spared_splits
    assert (k not in ref.edges) == (spared_splits == 1)
    assert (t in ref.refused) == refused


def test_run_is_the_one_entry_point_and_notifies_each_phase():
    """``run`` seeds, recovers the curves and refines, once each, notifying before each phase;
    the phases' seconds are in ``timings``; a second run is refused by the phase order."""
    ref = Refiner(*examples.uniform_iso(scale=0.5), RefineOptions(expected=100.0))
    seen = []
    ref.run(lambda fraction, message: seen.append((fraction, message.split()[0])))
    assert seen == [(0.0, "seeding"), (0.05, "initial"), (0.1, "refining")]
    assert ref.phase is Phase.REFINED and set(ref.timings) == {"initial_s", "refine_s"}
    with pytest.raises(RuntimeError, match="needs phase NEW"):
        ref.run(lambda fraction, message: None)


def test_the_curve_edge_level_splits_every_encroached_edge_on_the_exact_curve():
    ref = _evaluated_refiner()
    tri = ref.tri
    curves = [e.curve for e in ref.edges.values()]
    keys = [next(k for k, e in ref.edges.items() if e.curve == c) for c in (min(curves), max(curves))]
    ref.edges.encroached.update(keys)
    n0 = tri.n
    assert ref._refine_curve_edges() == 2
    assert not ref.edges.encroached and not set(keys) & set(ref.edges.keys())
    for s in (n0, n0 + 1):
        curve = ref.domain.curves[ref.site_curve[s]]
        assert np.array_equal(np.asarray(curve.point(ref.site_param[s]), dtype=float).reshape(2), tri.P[s])


def test_the_face_level_takes_violators_largest_radius_first_and_skips_dead_ones():
    ref = _evaluated_refiner()
    tri = ref.tri
    live = tri.live_ids()
    bad = live[tri.vstate[live] == 1][:40]
    tri.alive[bad[3]] = False                   # died earlier in the round
    order = ref._largest_first(bad)
    assert bad[3] not in order and len(order) == len(bad) - 1
    assert (np.diff(tri.R2[order]) <= 0).all()


def test_each_round_runs_the_curve_edge_level_before_the_face_level(monkeypatch):
    """Levels chained as in CGAL's Mesh_2: in every round that has work, the encroached curve
    edges are split before any violator is treated."""
    corners = [(0, 0), (1, 0), (1, 1), (0, 1)]
    square = Domain([Segment(corners[k], corners[(k + 1) % 4]) for k in range(4)])
    # the seed paper's bare start: refinement has curve edges and faces to treat
    ref = Refiner(square, am.constant(0.2, 0.02, math.radians(30)),
                  RefineOptions(curve_length=np.inf, seed_interior=False))
    ref.seed()
    ref.recover_curves()
    calls = []
    edges_level, faces_level = ref._refine_curve_edges, ref._refine_faces

    def edges_first():
        calls.append(("edges", len(ref.edges.encroached)))
        return edges_level()

    def faces_next(bad):
        calls.append(("faces", len(ref.edges.encroached)))
        return faces_level(bad)

    monkeypatch.setattr(ref, "_refine_curve_edges", edges_first)
    monkeypatch.setattr(ref, "_refine_faces", faces_next)
    ref.refine()
    assert calls and [name for name, _ in calls] == ["edges", "faces"] * (len(calls) // 2)
    # the curve-edge level only removes encroached edges (those it split)
    assert all(faces <= edges for (_, edges), (_, faces) in zip(calls[::2], calls[1::2]))
