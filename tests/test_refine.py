"""Progress safeguards of the refinement loop (voronoi/refine.py)."""
import math

import numpy as np
import pytest

import anisomesh
from anisomesh import examples
from anisomesh import metric as am
from anisomesh.geometry import Domain, Segment
from anisomesh.metric import graded
from anisomesh.verify import verify
from anisomesh.voronoi.refine import RefineOptions, Refiner


def test_refinement_does_not_stop_while_refused_violators_remain():
    """Violators refused once stay in the loop: when nothing else is left they get another
    try (before, they were skipped for good and the global checks kept finding them)."""
    domain, raw = examples.shock(scale=2)          # 16 violators after seeding
    field = graded(raw, 1.3, domain.bbox)
    ref = Refiner(domain, field, RefineOptions())
    ref.seed()
    ref.recover_curves()
    ref.drop_outside()
    ref.evaluate_pending()
    live = ref.tri.live_ids()
    bad = live[ref.flags[live] != 0]
    assert len(bad) > 10
    ref.refused.update(int(t) for t in bad)       # as if their first insertion had been refused
    ref.refine()
    live = ref.tri.live_ids()
    assert not (ref.flags[live] != 0).any()
    assert ref.stats["inserted"] > 0


@pytest.fixture(scope="module")
def turning_meshes():
    """A metric turning around a centre (22:1) at 25 degrees, at three scales: (spared splits,
    report) per mesh."""
    w = 1.873
    d = Domain([Segment((0, 0), (w, 0)), Segment((w, 0), (w, 1)), Segment((w, 1), (0, 1)), Segment((0, 1), (0, 0))])
    out = []
    for scale in (5.5, 4.0, 3.5):
        def sizes(x, y, scale=scale):
            return (np.full_like(x, 0.08 * scale), np.full_like(x, 0.00367 * scale),
                    np.arctan2(y - 0.578, x - 0.747) + math.pi / 2)
        metric = am.from_sizes(sizes, h_min=0.00367 * scale, h_max=0.08 * scale)
        mesh = anisomesh.generate(d, metric, min_angle=25.0)
        out.append((mesh.stats["spared_splits"], verify(mesh, d, mesh.metric, min_angle=25.0)))
    return out


@pytest.mark.slow
def test_a_short_curve_edge_spared_by_a_violator_is_split_when_its_centroid_fails_too(turning_meshes):
    """Some violators lie beyond curve edges already too short to split, and their centroids
    cannot go in either; the edge is split after all, and the meshes pass the verifier (but
    for encroachment, an engine defect: the xfail test below).  Which violators meet that is
    chaotic, so three scales are run and the path must be taken in at least one."""
    for _, report in turning_meshes:
        assert set(report.counts) <= {"curves.encroached"}, str(report)
    assert sum(spared for spared, _ in turning_meshes) > 0


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "engine defect, to be fixed separately (issue 13: one exact engine predicate): the engine "
    "tests encroachment on 15 samples per curve edge; on these meshes nodes own 0.5-3.4% of "
    "7 curve edges (1, 5 and 1 at the three scales) between the samples, relative excess "
    "down to -5.5%; confirmed by 2e6-point brute force"))
def test_turning_metric_meshes_are_not_encroached(turning_meshes):
    """The exact encroachment test on the three meshes of the turning metric."""
    for _, report in turning_meshes:
        assert "curves.encroached" not in report.counts, str(report)
