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
    bad = live[ref.tri.flags[live] != 0]
    assert len(bad) > 10
    ref.refused.update(int(t) for t in bad)       # as if their first insertion had been refused
    ref.refine()
    live = ref.tri.live_ids()
    assert not (ref.tri.flags[live] != 0).any()
    assert ref.stats["inserted"] > 0


@pytest.mark.slow
def test_a_short_curve_edge_spared_by_a_violator_is_split_when_its_centroid_fails_too():
    """A metric turning around a centre (22:1) at 25 degrees: some violators lie beyond curve
    edges already too short to split, and their centroids cannot go in either; the edge is
    split after all, and the meshes pass the verifier.  Which violators meet that is
    chaotic, so three scales are run and the path must be taken in at least one."""
    w = 1.873
    d = Domain([Segment((0, 0), (w, 0)), Segment((w, 0), (w, 1)), Segment((w, 1), (0, 1)), Segment((0, 1), (0, 0))])
    spared = 0
    for scale in (5.5, 4.0, 3.5):
        def sizes(x, y, scale=scale):
            return (np.full_like(x, 0.08 * scale), np.full_like(x, 0.00367 * scale),
                    np.arctan2(y - 0.578, x - 0.747) + math.pi / 2)
        metric = am.from_sizes(sizes, h_min=0.00367 * scale, h_max=0.08 * scale)
        mesh = anisomesh.generate(d, metric, min_angle=25.0)
        spared += mesh.stats["spared_splits"]
        report = verify(mesh, d, mesh.metric, min_angle=25.0)
        assert report.ok, str(report)
    assert spared > 0


def _square_with_hole_refiner():
    """A refiner on a square with a square hole, its curves recovered (no refinement)."""
    from anisomesh.geometry import Domain, Segment

    def loop(*p):
        return [Segment(p[k], p[(k + 1) % len(p)]) for k in range(len(p))]
    d = Domain(loop((0, 0), (1, 0), (1, 1), (0, 1)) + loop((0.4, 0.4), (0.6, 0.4), (0.6, 0.6), (0.4, 0.6)))
    ref = Refiner(d, am.constant(0.1, 0.1), RefineOptions())
    ref.seed()
    ref.recover_curves()
    return ref


def test_regions_label_the_domain_and_drop_the_hole_and_the_frame():
    """Flood fill: the frame's triangles and the hole's are outside (-1) and dropped; what is
    left is region 0, with the domain's area (Green's theorem)."""
    from anisomesh.voronoi import regions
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
