"""The refiner's global checks (voronoi/global_checks.py) find what the local tests miss."""
import numpy as np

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
    """An index over the sites, plus a stray site at ``extra`` (not in the triangulation)."""
    P, M = tri.P[: tri.n], tri.M[: tri.n]
    if extra is not None:
        P, M = np.vstack([P, extra]), np.vstack([M, M[:1]])
    return SiteIndex(P, M)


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
    z, _ = ref.edges.samples(e, tri.P, tri.M)
    hit = global_checks.encroached_edges(tri, ref.edges, _index(tri, z[len(z) // 2][None]))
    assert k in hit and len(hit) <= 3
