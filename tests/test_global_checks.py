"""The refiner's global checks (voronoi/global_checks.py) find what the local tests miss."""
import numpy as np
import pytest

from anisomesh import examples
from anisomesh.voronoi import global_checks
from anisomesh.voronoi.refine import RefineOptions, Refiner
from anisomesh.voronoi.search import SiteIndex


def _refined():
    ref = Refiner(*examples.uniform_iso(scale=0.5), RefineOptions())
    ref.seed()
    ref.recover_curves()
    ref.refine()
    return ref


def _index(tri, extra=None):
    """An index over the sites, plus a stray site at ``extra`` (not in the triangulation,
    with site 0's tensor).  The stray also takes the first free slot of the triangulation's
    arrays, where ``encroached_edges`` reads the positions and tensors of the index's sites
    (that slot held a zero tensor at the origin, which the exact test found closer than any
    end to every point)."""
    n = tri.n
    if extra is None:
        return SiteIndex(tri.P[:n], tri.M[:n])
    assert len(tri.P) > n
    tri.P[n], tri.M[n] = np.asarray(extra, dtype=float).reshape(2), tri.M[0]
    return SiteIndex(tri.P[: n + 1], tri.M[: n + 1])


def test_a_refined_mesh_passes_and_a_stray_site_is_found():
    ref = _refined()
    tri = ref.tri
    index = _index(tri)
    assert not len(global_checks.intruded_vertices(tri, index))
    assert global_checks.encroached_edges(tri, ref.edges, index) == []
    assert not global_checks.arc_wedge_points(tri, ref.edges, index)
    # a site at a triangle's Voronoi vertex intrudes it
    t = int(tri.live_ids()[tri.vstate[tri.live_ids()] == 1][0])
    assert t in global_checks.intruded_vertices(tri, _index(tri, tri.V[t][None]))
    # a site on the middle of a curve edge encroaches it (and only edges next to it)
    k, e = next(iter(ref.edges.items()))
    z = np.asarray(ref.domain.curves[e.curve].point(0.5 * (e.ta + e.tb)), dtype=float).reshape(1, 2)
    hit = global_checks.encroached_edges(tri, ref.edges, _index(tri, z))
    assert k in hit and len(hit) <= 3


def test_the_global_pass_finds_a_site_owning_a_sliver_between_fixed_samples():
    """A stray site just outside the disk, above the fraction 0.526 of an arc edge, with a
    tensor ten times finer along the arc, owns only a sliver of it (no point among the 15 the
    engine used to sample); the global pass, by its padded search and the exact predicate,
    finds that edge."""
    ref = _refined()
    tri = ref.tri
    k, e = next((k, e) for k, e in ref.edges.items() if ref.domain.curves[e.curve].__class__.__name__ == "CircularArc")
    curve = ref.domain.curves[e.curve]
    u = 0.526
    z = np.asarray(curve.point(e.ta + u * (e.tb - e.ta)), dtype=float).reshape(2)
    own = min(float(np.sqrt((z - tri.P[x]) @ tri.M[x] @ (z - tri.P[x]))) for x in (e.a, e.b))
    normal = (z - curve.center) / np.linalg.norm(z - curve.center)
    tangent = np.array([-normal[1], normal[0]])
    m = float(tri.M[e.a][0, 0])                        # the disk's metric is isotropic
    Me = m * (100.0 * np.outer(tangent, tangent) + np.outer(normal, normal))
    w = z + normal * own * np.sqrt(1 - 5e-4) / np.sqrt(m)
    old = np.unique(np.r_[np.arange(1, 9) / 9.0, np.arange(1, 8) / 8.0])
    zs = np.asarray(curve.point(e.ta + old * (e.tb - e.ta)), dtype=float)
    d_w = np.einsum("ki,ij,kj->k", zs - w, Me, zs - w)
    d_own = np.minimum(*(np.einsum("ki,ij,kj->k", zs - tri.P[x], tri.M[x], zs - tri.P[x]) for x in (e.a, e.b)))
    assert (d_w >= d_own).all()                     # no old sample is owned
    index = SiteIndex(np.vstack([tri.P[: tri.n], w]), np.vstack([tri.M[: tri.n], Me[None]]))
    assert k in global_checks.encroached_edges(tri, ref.edges, index)


@pytest.mark.parametrize("seed", [76, 86])
def test_each_incremental_pass_finds_what_a_full_pass_finds(seed):
    """Every global pass of a refinement that needs several (campaign seeds 76 and 86: 5
    and 7 passes): what the passes find against the sites added since the last
    (``Cleared``) is what the same checks find over all sites with nothing cleared."""
    import anisomesh
    from campaign import cases

    domain, metric, options = cases.build(cases.draw(seed))
    passes = []
    incremental = Refiner.global_checks

    def both(self):
        tri = self.tri
        index = SiteIndex(tri.P[: tri.n], tri.M[: tri.n])
        full = (global_checks.intruded_vertices(tri, index).tolist(),
                global_checks.encroached_edges(tri, self.edges, index),
                global_checks.arc_wedge_points(tri, self.edges, index))
        before = self.cleared
        cleared = global_checks.Cleared()      # a copy: the refiner's own pass starts from it
        cleared.n_sites, cleared.triangles, cleared.edges = before.n_sites, before.triangles, dict(before.edges)
        cleared.wedge_points = dict(before.wedge_points)
        mine = (global_checks.intruded_vertices(tri, index, cleared).tolist(),
                global_checks.encroached_edges(tri, self.edges, index, cleared))
        assert mine == full[:2]
        points = global_checks.arc_wedge_points(tri, self.edges, index, cleared)
        assert (points is None) == (full[2] is None)
        if points is not None:
            assert [t for t, _ in points] == [t for t, _ in full[2]]
            assert np.array_equal(np.array([z for _, z in points]).reshape(-1, 2),
                                  np.array([z for _, z in full[2]]).reshape(-1, 2))
        passes.append((tri.n, before.n_sites, len(full[0]) + len(full[1])))
        return incremental(self)

    Refiner.global_checks = both
    try:
        anisomesh.generate(domain, metric, **options)
    finally:
        Refiner.global_checks = incremental
    assert len(passes) >= 3
    assert any(n > n0 > 0 for n, n0, _ in passes)      # a pass tested added sites only


def test_a_site_added_after_a_pass_is_found_against_what_it_cleared():
    ref = _refined()
    tri, cleared = ref.tri, ref.cleared
    assert cleared.n_sites == tri.n and cleared.triangles.any() and cleared.edges
    t = int(np.flatnonzero(cleared.triangles)[0])
    k, e = next(iter(cleared.edges.items()))
    z = np.asarray(ref.domain.curves[e.curve].point(0.5 * (e.ta + e.tb)), dtype=float).reshape(2)
    for p in (tri.V[t].copy(), z):               # sites not in the triangulation, tested anyway
        tri.add_site(p, tri.M[e.a])
    index = SiteIndex(tri.P[: tri.n], tri.M[: tri.n])
    assert t in global_checks.intruded_vertices(tri, index, cleared)
    assert k in global_checks.encroached_edges(tri, ref.edges, index, cleared)
    assert not cleared.triangles[t] and k not in cleared.edges


def test_the_directional_cover_of_a_layer_wall_finds_what_every_pair_finds():
    """The cover of a curved wall under a thin layer pads each cut point by the metric's rate
    along the tangent and by the tangent's turn (``encroached_edges``): stray sites with thin
    tensors, placed at 0.995-1.05 of the nearer end's distance from random points of random
    edges, encroach exactly the edges that the exact predicate over every (edge, stray) pair
    finds (110).  With a fifth of the padding along the tangent, the search missed 9 of them."""
    from anisomesh import metric as am
    from anisomesh.geometry import Bezier, Domain, Segment
    from anisomesh.metric import conform_to_curves
    from anisomesh.metric.tensors import sizes_to_tensor
    from anisomesh.metric.turning import grade_for_domain

    wall = Bezier([(0.0, 0.0), (0.7, 0.6), (1.3, -0.5), (2.0, 0.0)])
    domain = Domain([wall, Segment((2.0, 0.0), (2.0, 1.0)), Segment((2.0, 1.0), (0.0, 1.0)),
                     Segment((0.0, 1.0), (0.0, 0.0))])
    layer = am.intersect(am.constant(0.1, 0.1), am.boundary_layer([wall], h_normal=0.001, h_tangent=0.1, growth=1.3))
    field = grade_for_domain(conform_to_curves(layer, domain.curves, 1.3), 1.3, domain, input_metric=layer)
    ref = Refiner(domain, field, RefineOptions())
    ref.seed()
    ref.recover_curves()
    ref.refine()
    tri = ref.tri
    assert global_checks.encroached_edges(tri, ref.edges, _index(tri)) == []
    keys = list(ref.edges.keys())
    es = [ref.edges[k] for k in keys]
    rng = np.random.default_rng(5)
    strays, tensors = [], []
    for _ in range(60):
        e = es[rng.integers(len(es))]
        curve, t = domain.curves[e.curve], e.ta + rng.uniform(0.02, 0.98) * (e.tb - e.ta)
        z, d = np.asarray(curve.point(t), dtype=float), np.asarray(curve.derivative(t), dtype=float)
        d /= np.hypot(*d)
        own = min(float(np.sqrt((z - tri.P[x]) @ tri.M[x] @ (z - tri.P[x]))) for x in (e.a, e.b))
        h = 10 ** rng.uniform(-3.5, -1)
        Mw = sizes_to_tensor(np.array([h * 10 ** rng.uniform(0, 2.7)]), np.array([h]),
                             np.array([rng.uniform(0, np.pi)]))[0]
        off = np.array([-d[1], d[0]]) * rng.choice([-1, 1]) * rng.uniform(0.2, 1.0) + d * rng.uniform(-0.3, 0.3)
        strays.append(z + off / np.sqrt(off @ Mw @ off) * own * rng.uniform(0.995, 1.05))
        tensors.append(Mw)
    strays, tensors = np.array(strays), np.array(tensors)
    # the strays take the slots after the sites, where encroached_edges reads the index's sites (see _index)
    assert len(tri.P) >= tri.n + len(strays)
    tri.P[tri.n: tri.n + len(strays)], tri.M[tri.n: tri.n + len(strays)] = strays, tensors
    index = SiteIndex(tri.P[: tri.n + len(strays)], tri.M[: tri.n + len(strays)])
    found = set(global_checks.encroached_edges(tri, ref.edges, index))
    e_of, w_of = np.repeat(np.arange(len(es)), len(strays)), np.tile(np.arange(len(strays)), len(es))
    curve_of, ends = np.array([e.curve for e in es]), np.array([(e.a, e.b) for e in es])
    hit = ref.edges.encroached_by_arrays(curve_of[e_of], ends[e_of], np.array([(e.ta, e.tb) for e in es])[e_of],
                                         strays[w_of], tensors[w_of], tri.P, tri.M)
    every_pair = {keys[i] for i in np.unique(e_of[hit])}
    assert len(every_pair) > 50 and found == every_pair
