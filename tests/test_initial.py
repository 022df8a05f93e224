"""The initial phase (voronoi/initial.py): curve sites, frame, first triangulation."""
import numpy as np

from anisomesh import metric as am
from anisomesh.geometry import Domain, Segment
from anisomesh.voronoi import initial


def _square(side=1.0):
    p = [(0, 0), (side, 0), (side, side), (0, side)]
    return Domain([Segment(p[k], p[(k + 1) % 4]) for k in range(4)])


def test_curve_sites_chain_every_piece_at_unit_metric_length():
    """A unit square at h = 0.1: each side gets 10 edges of metric length 1, chained from
    the piece's first vertex to its last at increasing exact parameters."""
    d = _square()
    P, site_curve, site_param, edges = initial.curve_sites(d, am.constant(0.1, 0.1), 1.0)
    assert len(P) == len(site_curve) == len(site_param) == 40
    assert len(edges) == 40
    for k in range(len(d.piece_curve)):
        mine = [e for e in edges if e.piece == k]
        assert mine[0].a == d.piece_vertices[k][0] and mine[-1].b == d.piece_vertices[k][1]
        assert all(u.b == v.a and u.tb == v.ta for u, v in zip(mine, mine[1:]))
        assert all(e.ta < e.tb for e in mine)
        lengths = [np.hypot(*(P[e.b] - P[e.a])) for e in mine]
        assert np.allclose(lengths, 0.1)
    for e in edges:      # the sites lie on their curves at their parameters
        for s, t in ((e.a, e.ta), (e.b, e.tb)):
            assert np.allclose(d.curves[e.curve].point(t), P[s], atol=1e-15)
    # without seeding (infinite length) only the PRCG's vertices remain
    P, _, _, edges = initial.curve_sites(d, am.constant(0.1, 0.1), np.inf)
    assert len(P) == len(d.vertices) and len(edges) == len(d.piece_curve)


def test_frame_and_initial_triangulation_keep_the_domain_off_the_hull():
    """The eight frame sites surround the bounding box; the first triangulation covers all
    sites, counter-clockwise, and no domain site is on its hull."""
    d = _square(2.0)
    P, *_ = initial.curve_sites(d, am.constant(0.5, 0.5), 1.0)
    M = np.tile(np.eye(2), (len(P), 1, 1))
    frame, Mframe = initial.frame_sites(d.bbox, M)
    assert frame.shape == (8, 2) and np.allclose(Mframe, np.eye(2))
    assert (np.abs(frame - 1.0).max(axis=1) == 2.0).all()
    tri = initial.initial_triangulation(np.vstack([P, frame]), np.vstack([M, Mframe]))
    live = tri.live_ids()
    a, b, c = (tri.P[tri.T[live, i]] for i in range(3))
    area = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    assert (area > 0).all() and np.isclose(area.sum(), 16.0)      # the frame's 4 x 4 box
    hull = {int(tri.T[t, (i + 1) % 3]) for t in live for i in range(3) if tri.N[t, i] < 0}
    assert hull <= set(range(len(P), len(P) + 8))
    assert set(np.unique(tri.T[live]).tolist()) == set(range(len(P) + 8))
