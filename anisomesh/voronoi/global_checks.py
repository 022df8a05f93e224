"""The refiner's global checks: sound searches over all sites for what local tests miss.

When no local violator is left, a :class:`.SiteIndex` over every site (k-d trees per
metric bucket, radii from eigenvalue bounds, docs/design.md section 6.4) finds Voronoi
vertices with a closer site than their own, curve edges a foreign site encroaches, and
Voronoi arcs that leave their wedge between two wedged ends (docs/design.md section 3.7).
These functions only find; the refiner marks and inserts.

A pass tests what the previous pass cleared against the sites added since only
(:class:`Cleared`): once refinement has few violators left, a pass adds a few dozen sites to
thousands (campaign seed 281: six passes after the first, 5 to 291 new sites each among
6,000), and testing every triangle and curve edge against every site again was a third of
that case's refinement.
"""
from __future__ import annotations

from typing import Dict, List, Optional, Tuple

import numpy as np

from .curve_edges import CurveEdge, CurveEdgeRegistry, Key, key
from .encroachment import curvature_bound, root_eigenvalues, speed_bound
from .predicates import dist2, wedge_bisector_points
from .search import SiteIndex
from .triangulation import DualTriangulation

#: an arc's wedge point must lie strictly inside the chord between the arc's ends, by this
#: fraction of it
ARC_MARGIN = 1e-6
#: pieces per curve edge of the candidate search for encroaching sites, at least
COVER_INTERVALS = 16
#: more pieces where the ends' metric is fine across the edge: as many as keep the padding
#: ``sqrt(lmax) delta`` of an end within this many metric units (up to ``MAX_COVER`` pieces)
COVER_PAD = 0.5
MAX_COVER = 4096


class Cleared:
    """What the previous global pass found clean (no site closer to a triangle's Voronoi
    vertex than its own, no foreign site encroaching a curve edge, which wedge-line points
    of the Voronoi arcs a third site owns), and how many sites it tested them against;
    :meth:`added` indexes the sites added since.

    The next pass tests these against the added sites only, and that finds what a test
    against every site would: nothing such a test reads changes once made.  Sites are only
    appended during refinement (positions and tensors are never edited after seeding), a
    triangle is killed and never edited (its Voronoi vertex and radius are set once, when it
    is evaluated, and its id is never reused), and a curve edge is split, never edited (an
    edge counts as cleared only while the registry holds the same object).  So every pair of
    a cleared item and an old site fails the exact test again, and only pairs with a new site
    are left; what was found, not cleared, is tested against every site again.
    """

    def __init__(self) -> None:
        self.n_sites = 0
        #: by triangle id (up to the triangle count of the last pass): cleared
        self.triangles = np.zeros(0, dtype=bool)
        #: the cleared curve edges by key, as the registry held them then
        self.edges: Dict[Key, CurveEdge] = {}
        #: the arcs' wedge-line points tested (see :func:`arc_wedge_points`): owned by a
        #: third site or not
        self.wedge_points: Dict[Tuple[int, int, int], bool] = {}
        self._added: Optional[SiteIndex] = None

    def added(self, tri: DualTriangulation) -> Optional[SiteIndex]:
        """A :class:`.SiteIndex` of the sites added since the last pass (site ``k`` of it is
        site ``n_sites + k`` of ``tri``), or None when there are none."""
        if tri.n == self.n_sites:
            return None
        if self._added is None or len(self._added.P) != tri.n - self.n_sites:
            self._added = SiteIndex(tri.P[self.n_sites: tri.n], tri.M[self.n_sites: tri.n])
        return self._added

    def finish(self, tri: DualTriangulation) -> None:
        """The pass is over: the sites it tested are those of ``tri`` now."""
        self.n_sites, self._added = tri.n, None


def _closer_since(tri: DualTriangulation, index: SiteIndex, cleared: Optional[Cleared], q: np.ndarray,
                  r2: np.ndarray, owners: np.ndarray, old: np.ndarray) -> np.ndarray:
    """Which points ``q`` (squared radii ``r2``) a site other than their ``owners`` is closer
    to (:meth:`.SiteIndex.any_closer`): over every site, except for the ``old`` ones, which
    the last pass cleared: over the sites added since only (none of them is an owner)."""
    hit = np.zeros(len(q), dtype=bool)
    fresh = np.flatnonzero(~old)
    hit[fresh] = index.any_closer(q[fresh], r2[fresh], owners[fresh])
    added = cleared.added(tri) if cleared is not None else None
    kept = np.flatnonzero(old)
    if len(kept) and added is not None:
        hit[kept] = added.any_closer(q[kept], r2[kept], np.full((len(kept), 1), -1, dtype=np.int64))
    return hit


def intruded_vertices(tri: DualTriangulation, index: SiteIndex, cleared: Optional[Cleared] = None) -> np.ndarray:
    """The live triangles with a Voronoi vertex that a site other than their own is closer to
    (in its own metric) than their radius.  With ``cleared``, the triangles it cleared are
    tested against the added sites only, and it is updated with those found clean."""
    live = tri.live_ids()
    ids = live[tri.vstate[live] == 1]
    if not len(ids):
        return ids
    old = np.zeros(len(ids), dtype=bool)
    if cleared is not None:
        known = ids < len(cleared.triangles)
        old[known] = cleared.triangles[ids[known]]
    hit = _closer_since(tri, index, cleared, tri.V[ids], tri.R2[ids], tri.T[ids], old)
    if cleared is not None:
        cleared.triangles = np.zeros(tri.m, dtype=bool)
        cleared.triangles[ids[~hit]] = True
    return ids[hit]


def encroached_edges(tri: DualTriangulation, edges: CurveEdgeRegistry, index: SiteIndex,
                     cleared: Optional[Cleared] = None) -> List[Key]:
    """The curve edges that a site other than their ends encroaches (the exact predicate of
    :mod:`.encroachment`), in registry order.  With ``cleared``, the edges it cleared are
    tested against the added sites only, and it is updated with those found clean.

    Candidates by a sound search: each edge is cut into pieces of parameter, so that every
    point z of it lies within ``delta`` (half a piece's arc length bound) of one of the cut
    points z_j, and then at ``z_j + s delta tau_j + e`` with ``|s| <= 1``, ``tau_j`` the unit
    tangent at z_j and ``|e| <= kappa delta^2`` (``kappa`` a curvature bound of the edge,
    :func:`.encroachment.curvature_bound`: the tangent turns by at most ``kappa delta`` on
    the way).  So ``min(d_a, d_b)`` grows by at most ``max_x |F_x delta tau_j| +
    sqrt(lmax) kappa delta^2`` from z_j to z (x the ends), and a site w closer than it at z
    is within ``|F_w delta tau_j| + sqrt(lmax(M_w)) kappa delta^2`` more of z_j:
    :meth:`.SiteIndex.pairs_within` with that padding (``along``, ``pad``) misses none.  An
    edge gets ``COVER_INTERVALS`` pieces, or as many as keep its ends' growth over half a
    piece within ``COVER_PAD`` metric units, up to ``MAX_COVER``.  The growth along the
    tangent is the metric's rate along the wall, not its largest: with the isotropic bound
    ``sqrt(lmax) delta`` a boundary layer's wall edge needed thousands of pieces at 4,000:1
    (campaign seed 361: 7.3 s of its 64 s), and with fewer pieces padded every site's radius
    by tens of its normal sizes (a hundred times the pairs the exact test kept).
    """
    keys = list(edges.keys())
    if not keys:
        return []
    es = [edges[k] for k in keys]
    ends = np.asarray([(e.a, e.b) for e in es], dtype=np.int64)
    curve_of = np.asarray([e.curve for e in es], dtype=np.int64)
    ta = np.asarray([e.ta for e in es], dtype=float)
    tb = np.asarray([e.tb for e in es], dtype=float)
    P, M = tri.P, tri.M
    a, b = ends[:, 0], ends[:, 1]
    root = np.maximum(root_eigenvalues(M[a])[0], root_eigenvalues(M[b])[0])
    arc, kappa = np.zeros(len(es)), np.zeros(len(es))
    for c in np.unique(curve_of):
        k = np.flatnonzero(curve_of == c)
        arc[k] = speed_bound(edges.curves[int(c)], ta[k], tb[k]) * (tb - ta)[k]
        kappa[k] = curvature_bound(edges.curves[int(c)], ta[k], tb[k])
    # pieces: as many as keep the ends' growth over half a piece, delta (rate along the chord)
    # + kappa delta^2 sqrt(lmax) (the tangent's turn), within COVER_PAD metric units
    chord = P[b] - P[a]
    chord = chord / np.maximum(np.hypot(chord[:, 0], chord[:, 1]), 1e-300)[:, None]
    rate = np.sqrt(np.maximum(np.einsum("ki,kij,kj->k", chord, M[a], chord),
                              np.einsum("ki,kij,kj->k", chord, M[b], chord)))
    turn = kappa * root
    half = 2.0 * COVER_PAD / np.maximum(rate + np.sqrt(rate * rate + 4.0 * turn * COVER_PAD), 1e-300)
    n = np.clip(np.ceil(0.5 * arc / half), COVER_INTERVALS, MAX_COVER).astype(np.int64)
    # the cut points of every edge, edge by edge: query j belongs to edge edge_of[j]
    edge_of = np.repeat(np.arange(len(es)), n + 1)
    first = np.cumsum(n + 1) - (n + 1)
    u = (np.arange(len(edge_of)) - first[edge_of]) / n[edge_of]
    t = ta[edge_of] + (tb - ta)[edge_of] * u
    z, tangent = np.zeros((len(t), 2)), np.zeros((len(t), 2))
    for c in np.unique(curve_of):
        k = np.flatnonzero(curve_of[edge_of] == c)
        z[k] = np.asarray(edges.curves[int(c)].point(t[k]), dtype=float).reshape(-1, 2)
        tangent[k] = np.asarray(edges.curves[int(c)].derivative(t[k]), dtype=float).reshape(-1, 2)
    tangent /= np.maximum(np.hypot(tangent[:, 0], tangent[:, 1]), 1e-300)[:, None]
    # every point of an edge lies within delta (arc length) of a cut point z: at z + s delta
    # tangent + e, |s| <= 1, |e| <= delta * kappa delta (the tangent turns by at most that)
    delta = 0.5 * arc / n * (1 + 1e-9)
    qa, qb = a[edge_of], b[edge_of]
    own = np.sqrt(np.minimum(dist2(z, P[qa], M[qa]), dist2(z, P[qb], M[qb])))
    along = delta[edge_of][:, None] * tangent
    pad = (delta * kappa * delta)[edge_of] * (1 + 1e-9)
    grow = np.maximum(np.sqrt(dist2(z + along, z, M[qa])), np.sqrt(dist2(z + along, z, M[qb])))
    r2 = (own + grow + root[edge_of] * pad) ** 2
    old = np.zeros(len(es), dtype=bool)
    if cleared is not None:
        old = np.asarray([cleared.edges.get(k) is e for k, e in zip(keys, es)], dtype=bool)
    fresh = np.flatnonzero(~old[edge_of])
    qi, w = index.pairs_within(z[fresh], r2[fresh], pad=pad[fresh], along=along[fresh])
    qi = fresh[qi]
    added = cleared.added(tri) if cleared is not None else None
    if old.any() and added is not None:
        kept = np.flatnonzero(old[edge_of])
        qi_old, w_old = added.pairs_within(z[kept], r2[kept], pad=pad[kept], along=along[kept])
        qi, w = np.concatenate([qi, kept[qi_old]]), np.concatenate([w, w_old + cleared.n_sites])
    # distinct (edge, site) pairs in lexicographic order, by one integer key per pair (a
    # row-wise unique sorts structured rows, several times slower)
    span = int(w.max()) + 1 if len(w) else 1
    flat = np.unique(edge_of[qi] * span + w)
    pair = np.column_stack([flat // span, flat % span])
    pair = pair[(pair[:, 1] != a[pair[:, 0]]) & (pair[:, 1] != b[pair[:, 0]])]
    hit = np.zeros(len(es), dtype=bool)
    if len(pair):
        e_ids, w_ids = pair[:, 0], pair[:, 1]
        found = edges.encroached_by_arrays(curve_of[e_ids], ends[e_ids], np.column_stack([ta, tb])[e_ids],
                                           P[w_ids], M[w_ids], P, M)
        hit[e_ids[found]] = True
    if cleared is not None:
        cleared.edges = {k: e for k, e, h in zip(keys, es, hit) if not h}
    return [k for k, h in zip(keys, hit) if h]


def arc_wedge_points(tri: DualTriangulation, edges: CurveEdgeRegistry, index: SiteIndex,
                     cleared: Optional[Cleared] = None) -> Optional[List[Tuple[int, np.ndarray]]]:
    """Where Voronoi arcs leave their wedge between their ends: ``(triangle, point)`` pairs,
    or None when no arc crosses a wedge boundary line between its ends at all.

    An arc of edge (a, b) runs between the vertices of its two triangles (for a curve edge
    on the boundary: from the vertex to the point of the curve equidistant from a and b).
    Where a wedge boundary line meets the bisector between those ends, with no site closer
    than a and b, the arc leaves the wedge: that point is a wedge violator of the edge's
    triangle (the one of lower id for an interior edge).

    With ``cleared``, a point some third site owned at the last pass is owned still, one
    that none did is tested against the added sites only (a point is known by its arc's
    triangle, the other triangle or for a boundary arc the side, and which of the
    bisector's points it is: an arc between the same two immutable triangles, or from the
    same triangle to its curve, is the same arc), and ``cleared`` is updated.
    """
    live = tri.live_ids()
    live = live[tri.vstate[live] == 1]
    tk, ik, other, e1, e2 = [], [], [], [], []
    boundary: List = []      # the boundary arcs' curve edges, of all three sides: one root search
    for i in range(3):
        u = tri.N[live, i]
        a, b = tri.T[live, (i + 1) % 3], tri.T[live, (i + 2) % 3]
        inner = (u >= 0) & (live < u)
        inner[inner] &= tri.vstate[u[inner]] == 1
        tk.append(live[inner])
        ik.append(np.full(int(inner.sum()), i))
        other.append(u[inner])
        e1.append(tri.V[live[inner]])
        e2.append(tri.V[u[inner]])
        outer = np.flatnonzero((u < 0) & tri.C[live, i])
        found_edges = [(k, edges.get(key(int(a[k]), int(b[k])))) for k in outer]
        keep = np.asarray([k for k, e in found_edges if e is not None], dtype=np.int64)
        tk.append(live[keep])
        ik.append(np.full(len(keep), i))
        other.append(np.full(len(keep), -1 - i))
        e1.append(tri.V[live[keep]])
        e2.append(np.full((len(keep), 2), np.nan))
        boundary += [e for _, e in found_edges if e is not None]
    tk, ik, other = np.concatenate(tk), np.concatenate(ik), np.concatenate(other)
    if not len(tk):
        return None
    a, b = tri.T[tk, (ik + 1) % 3], tri.T[tk, (ik + 2) % 3]
    Z = wedge_bisector_points(tri.P[a], tri.M[a], tri.P[b], tri.M[b])
    # the points where the boundary arcs meet their curves (in ``boundary``'s order),
    # solved together (each point depends on its own edge only) and put in place of the
    # placeholders; only for the arcs whose wedge lines meet their bisector at all (none
    # under a constant metric; solving every arc was a third of the global checks on the
    # bench's curves case)
    e1, e2 = np.vstack(e1), np.vstack(e2)
    outer = np.flatnonzero(other < 0)
    crossed = np.isfinite(Z[outer]).all(axis=2).any(axis=1)
    if crossed.any():
        e2[outer[crossed]] = edges.equidistant_points([boundary[j] for j in np.flatnonzero(crossed)],
                                                      tri.P, tri.M)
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
    owners = np.column_stack([a[kk], b[kk], b[kk]])
    owned, free = np.zeros(len(kk), dtype=bool), np.zeros(len(kk), dtype=bool)   # at the last pass
    if cleared is not None:
        names = list(zip(tk[kk].tolist(), other[kk].tolist(), mm.tolist()))
        before = [cleared.wedge_points.get(n) for n in names]
        owned = np.asarray([v is True for v in before], dtype=bool)
        free = np.asarray([v is False for v in before], dtype=bool)
    hit = owned.copy()
    test = np.flatnonzero(~owned)
    hit[test] = _closer_since(tri, index, cleared, z[test], r2[test], owners[test], free[test])
    if cleared is not None:
        cleared.wedge_points = dict(zip(names, hit.tolist()))
    on_arc = ~hit
    return [(int(tk[k]), zz) for k, zz in zip(kk[on_arc], z[on_arc])]
