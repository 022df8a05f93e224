"""The refiner's global checks: sound searches over all sites for what local tests miss.

When no local violator is left, a :class:`.SiteIndex` over every site (k-d trees per
metric bucket, radii from eigenvalue bounds, docs/design.md section 6.4) finds Voronoi
vertices with a closer site than their own, curve edges a foreign site encroaches, and
Voronoi arcs that leave their wedge between two wedged ends (docs/design.md section 3.7).
These functions only find; the refiner marks and inserts.
"""
from __future__ import annotations

from typing import List, Optional, Tuple

import numpy as np

from .curve_edges import CurveEdgeRegistry, Key, key
from .predicates import dist2, wedge_bisector_points
from .search import SiteIndex
from .triangulation import DualTriangulation

#: an arc's wedge point must lie strictly inside the chord between the arc's ends, by this
#: fraction of it
ARC_MARGIN = 1e-6


def intruded_vertices(tri: DualTriangulation, index: SiteIndex) -> np.ndarray:
    """The live triangles with a Voronoi vertex that a site other than their own is closer to
    (in its own metric) than their radius."""
    live = tri.live_ids()
    ids = live[tri.vstate[live] == 1]
    if not len(ids):
        return ids
    return ids[index.any_closer(tri.V[ids], tri.R2[ids], tri.T[ids])]


def encroached_edges(tri: DualTriangulation, edges: CurveEdgeRegistry, index: SiteIndex) -> List[Key]:
    """The curve edges with a sample (:meth:`.CurveEdgeRegistry.samples`) that a site other
    than the edge's ends is closer to than the ends are, in registry order."""
    keys = list(edges.keys())
    if not keys:
        return []
    zs, r2s, owners = [], [], []
    for k in keys:
        e = edges[k]
        z, own = edges.samples(e, tri.P, tri.M)
        zs.append(z)
        r2s.append(own)
        owners.append(np.tile([e.a, e.b, e.b], (len(z), 1)))
    hit = index.any_closer(np.vstack(zs), np.concatenate(r2s), np.vstack(owners))
    per_edge = hit.reshape(len(keys), -1).any(axis=1)
    return [k for k, h in zip(keys, per_edge) if h]


def arc_wedge_points(tri: DualTriangulation, edges: CurveEdgeRegistry, index: SiteIndex
                     ) -> Optional[List[Tuple[int, np.ndarray]]]:
    """Where Voronoi arcs leave their wedge between their ends: ``(triangle, point)`` pairs,
    or None when no arc crosses a wedge boundary line between its ends at all.

    An arc of edge (a, b) runs between the vertices of its two triangles (for a curve edge
    on the boundary: from the vertex to the point of the curve equidistant from a and b).
    Where a wedge boundary line meets the bisector between those ends, with no site closer
    than a and b, the arc leaves the wedge: that point is a wedge violator of the edge's
    triangle (the one of lower id for an interior edge).
    """
    live = tri.live_ids()
    live = live[tri.vstate[live] == 1]
    tk, ik, e1, e2 = [], [], [], []
    for i in range(3):
        u = tri.N[live, i]
        a, b = tri.T[live, (i + 1) % 3], tri.T[live, (i + 2) % 3]
        inner = (u >= 0) & (live < u)
        inner[inner] &= tri.vstate[u[inner]] == 1
        tk.append(live[inner])
        ik.append(np.full(int(inner.sum()), i))
        e1.append(tri.V[live[inner]])
        e2.append(tri.V[u[inner]])
        outer = np.flatnonzero((u < 0) & tri.C[live, i])
        found_edges = [(k, edges.get(key(int(a[k]), int(b[k])))) for k in outer]
        keep = np.asarray([k for k, e in found_edges if e is not None], dtype=np.int64)
        tk.append(live[keep])
        ik.append(np.full(len(keep), i))
        e1.append(tri.V[live[keep]])
        e2.append(edges.equidistant_points([e for _, e in found_edges if e is not None], tri.P, tri.M))
    tk, ik = np.concatenate(tk), np.concatenate(ik)
    if not len(tk):
        return None
    e1, e2 = np.vstack(e1), np.vstack(e2)
    a, b = tri.T[tk, (ik + 1) % 3], tri.T[tk, (ik + 2) % 3]
    Z = wedge_bisector_points(tri.P[a], tri.M[a], tri.P[b], tri.M[b])
    chord = e2 - e1
    L2 = np.einsum("ki,ki->k", chord, chord)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.einsum("kmi,ki->km", Z - e1[:, None], chord) / L2[:, None]
        between = np.isfinite(Z).all(axis=2) & (s > ARC_MARGIN) & (s < 1 - ARC_MARGIN)
    kk, mm = np.nonzero(between)
    if not len(kk):
        return None
    z = Z[kk, mm]
    r2 = dist2(z, tri.P[a[kk]], tri.M[a[kk]])
    on_arc = ~index.any_closer(z, r2, np.column_stack([a[kk], b[kk], b[kk]]))
    return [(int(tk[k]), zz) for k, zz in zip(kk[on_arc], z[on_arc])]
