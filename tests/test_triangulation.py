"""The array-based dual triangulation: batched flips keep a consistent structure."""
import numpy as np
from scipy.spatial import Delaunay

from anisomesh.voronoi.triangulation import DualTriangulation


def _triangulation(n: int, seed: int) -> DualTriangulation:
    rng = np.random.default_rng(seed)
    P = rng.random((n, 2))
    tris = Delaunay(P).simplices.astype(np.int64)
    a, b, c = P[tris[:, 0]], P[tris[:, 1]], P[tris[:, 2]]
    neg = ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])) < 0
    tris[neg] = tris[neg][:, [0, 2, 1]]
    return DualTriangulation(P, np.tile(np.eye(2), (n, 1, 1)), tris)


def _edge_set(tri: DualTriangulation, flagged: bool):
    live = tri.live_ids()
    out = set()
    for t in live:
        for i in range(3):
            if bool(tri.C[t, i]) == flagged:
                out.add(frozenset((int(tri.T[t, (i + 1) % 3]), int(tri.T[t, (i + 2) % 3]))))
    return out


def _disjoint_edges(tri: DualTriangulation, rng, share: float):
    used, ts, es = set(), [], []
    for t in tri.live_ids():
        for i in range(3):
            u = int(tri.N[t, i])
            if u >= 0 and t not in used and u not in used and rng.random() < share:
                used |= {int(t), u}
                ts.append(int(t))
                es.append(i)
    return np.array(ts, dtype=np.int64), np.array(es, dtype=np.int64)


def test_flip_many_keeps_links_orientation_and_curve_flags():
    rng = np.random.default_rng(1)
    tri = _triangulation(400, 0)
    # flag some edges as curve edges (both sides)
    for t in tri.live_ids()[::7]:
        u = tri.N[t, 0]
        if u >= 0:
            tri.C[t, 0] = True
            a, b = tri.T[t, 1], tri.T[t, 2]
            tri.C[u, tri.edge_index(u, a, b)] = True
    curves = _edge_set(tri, True)
    for _ in range(5):  # adjacent quadrilaterals in the same batch, several rounds
        t, i = _disjoint_edges(tri, rng, 0.6)
        n_live = len(tri.live_ids())
        made = tri.flip_many(t, i)
        assert 0 < len(made) <= len(t)
        assert len(tri.live_ids()) == n_live
        links = tri.N[: tri.m].copy()
        tri._link_all()
        live = tri.live_ids()
        assert (links[live] == tri.N[live]).all()
        T, P = tri.T[live], tri.P
        area = ((P[T[:, 1], 0] - P[T[:, 0], 0]) * (P[T[:, 2], 1] - P[T[:, 0], 1])
                - (P[T[:, 1], 1] - P[T[:, 0], 1]) * (P[T[:, 2], 0] - P[T[:, 0], 0]))
        assert (area > 0).all()
        assert _edge_set(tri, True) == curves          # curve edges never flip and keep flags
        assert tri.alive[tri.vert_tri[: tri.n]].all()


def test_flip_many_skips_curve_hull_and_non_convex_edges():
    tri = _triangulation(60, 2)
    live = tri.live_ids()
    hull = [(t, i) for t in live for i in range(3) if tri.N[t, i] < 0]
    t, i = hull[0]
    assert len(tri.flip_many(np.array([t]), np.array([i]))) == 0
    t = live[0]
    i = int(np.flatnonzero(tri.N[t] >= 0)[0])
    tri.C[t, i] = True
    assert len(tri.flip_many(np.array([t]), np.array([i]))) == 0
    # a non-convex quadrilateral: (0,0), (1,0), (0.2,0.2), (0,1) around diagonal (1,0)-(0,1)
    P = np.array([[0.0, 0.0], [1.0, 0.0], [0.2, 0.2], [0.0, 1.0]])
    tri = DualTriangulation(P, np.tile(np.eye(2), (4, 1, 1)), np.array([[0, 1, 2], [0, 2, 3], [1, 3, 2]]))
    t = int(np.flatnonzero([set(tri.T[k]) == {0, 1, 2} for k in range(3)])[0])
    i = tri.edge_index(t, 1, 2)
    assert len(tri.flip_many(np.array([t]), np.array([i]))) == 0


def test_splitting_the_edge_at_a_free_curve_end_keeps_the_end():
    """The free end v of a dangling curve edge (v, x) has a full star of triangles; a cavity
    holding all of them would make v vanish when the edge is split.  One of its triangles is
    given up instead, and v keeps live triangles."""
    ring = [(np.cos(a), np.sin(a)) for a in np.linspace(0.0, 2 * np.pi, 7)[:-1]]
    P = np.array([(0.0, 0.0)] + ring)                   # v = 0, x = 1 at (1, 0)
    tris = np.array([(0, 1 + k, 1 + (k + 1) % 6) for k in range(6)])
    tri = DualTriangulation(P, np.tile(np.eye(2), (7, 1, 1)), tris)
    for t in tri.live_ids():                             # the curve edge (0, 1), both sides
        if 1 in tri.T[t]:
            tri.C[t, tri.edge_index(t, 0, 1)] = True
    live = tri.live_ids()
    tri.V[live], tri.R2[live], tri.vstate[live] = (0.3, 0.0), 100.0, 1   # every triangle joins
    q = np.array([0.5, 0.0])
    seeds = tri.triangles_of_edge(0, 1)
    s, _ = tri.insert(q, np.eye(2), seeds, split_edge=(0, 1))
    assert len(tri.star(0)) >= 1 and len(tri.star(1)) >= 1 and len(tri.star(s)) >= 1
    assert all(len(tri.star(v)) for v in range(tri.n))


def test_a_cavity_that_would_swallow_a_site_gives_up_triangles_instead():
    """A coarse new site (tensor 1e-4 I among unit ones) is closer, in its own metric, than
    the owners of every Voronoi vertex around its neighbour v: the Bowyer-Watson cavity
    encloses v.  It is shrunk until v is on its boundary, instead of refusing the insertion."""
    from anisomesh.voronoi.predicates import circumcentres_in_metric
    tri = _triangulation(80, 3)
    live = tri.live_ids()
    P3 = tri.P[tri.T[live]]
    V = circumcentres_in_metric(P3, np.tile(np.eye(2), (len(live), 1, 1)))
    tri.V[live], tri.R2[live], tri.vstate[live] = V, ((V - P3[:, 0]) ** 2).sum(axis=1), 1
    v = int(np.argmin(((tri.P[: tri.n] - 0.5) ** 2).sum(axis=1)))     # an inner site
    q = tri.P[v] + np.array([1e-3, 2e-3])
    home = tri.locate(q, int(tri.vert_tri[v]))
    n_before, sites_before = tri.n, set(np.unique(tri.T[live]).tolist())
    s, new = tri.insert(q, 1e-4 * np.eye(2), [home])
    assert s == n_before and len(new) >= 3
    live = tri.live_ids()
    T = tri.T[live]
    assert sites_before | {s} == set(np.unique(T).tolist())           # nothing swallowed
    P = tri.P
    area = ((P[T[:, 1], 0] - P[T[:, 0], 0]) * (P[T[:, 2], 1] - P[T[:, 0], 1])
            - (P[T[:, 1], 1] - P[T[:, 0], 1]) * (P[T[:, 2], 0] - P[T[:, 0], 0]))
    assert (area > 0).all()
    for t in live:
        for i in range(3):
            u = tri.N[t, i]
            if u >= 0:
                assert tri.alive[u] and t in tri.N[u]
