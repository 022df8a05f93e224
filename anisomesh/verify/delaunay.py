"""``delaunay.*`` checks: the anisotropic Delaunay property and the wedges (docs/design.md
section 4.2).

``delaunay.vertex``: each triangle has a Voronoi vertex (a root of the two conics: first the
one Newton reaches from the averaged circumcentre, else every root of the all-roots solver,
:mod:`anisomesh.voronoi.conic`, the verifier's only engine import) whose nearest sites, by an
exact search over all nodes, are its three vertices.  ``delaunay.wedge``: that vertex and each
Voronoi arc (dual of a mesh edge, between the vertices of its two triangles, or from the vertex
to the curve for a boundary edge) lie in ``wedge(v1, v2)`` of their owners.
"""
from __future__ import annotations

import numpy as np

from ..voronoi.conic import voronoi_vertex_newton_batch, voronoi_vertices_all_roots_batch
from .report import Report, ids_tuple
from .sites import SiteIndex
from .tensors import TIE, d2
from .topology import Topology

#: triangles per chunk of the all-roots solve
ROOT_CHUNK = 20000


def check_delaunay(topo: Topology, index: SiteIndex, domain, report: Report) -> None:
    """``delaunay.vertex``: each triangle has a Voronoi vertex whose nearest sites are its three
    vertices; then ``delaunay.wedge`` on those vertices and on the arcs between them."""
    P, T, M = topo.P, topo.T, topo.M
    nt = len(T)
    q = np.full((nt, 2), np.nan)
    r2 = np.full(nt, np.nan)
    ok = np.zeros(nt, dtype=bool)
    for start in range(0, nt, ROOT_CHUNK):
        tc = T[start:start + ROOT_CHUNK]
        Pc, Mc = P[tc], M[tc]
        # cheap first try (Newton from the averaged circumcentre), then all roots
        first = voronoi_vertex_newton_batch(Pc, Mc, roundoff=True)
        todo = np.arange(len(tc))
        todo = _accept_roots(topo, index, todo, first, tc, start, q, r2, ok)
        if len(todo):
            roots = voronoi_vertices_all_roots_batch(Pc[todo], Mc[todo], roundoff=True)    # (k, 4, 2)
            pos = np.full(len(tc), -1, dtype=np.int64)
            pos[todo] = np.arange(len(todo))
            for j in range(roots.shape[1]):
                if not len(todo):
                    break
                cand = np.full((len(tc), 2), np.nan)
                cand[todo] = roots[pos[todo], j]
                todo = _accept_roots(topo, index, todo, cand, tc, start, q, r2, ok)
    cen = P[T].mean(axis=1)
    report.add_many("delaunay.vertex", ~ok,
                 lambda i: f"triangle {i} {ids_tuple(T[i])} has no Voronoi vertex whose nearest sites are its "
                           "vertices (not anisotropic Delaunay)", lambda i: cen[i], lambda i: (i,))
    _check_vertex_wedges(topo, report, q, ok)
    _check_arc_wedges(topo, index, domain, report, q, ok)

def _accept_roots(topo: Topology, index: SiteIndex, todo: np.ndarray, cand: np.ndarray, tc: np.ndarray, start: int,
                  q: np.ndarray, r2: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """Accept cand[todo] where no other site is closer; return the triangles still open."""
    P, M = topo.P, topo.M
    c = cand[todo]
    has = np.all(np.isfinite(c), axis=1)
    sel, c = todo[has], c[has]
    if not len(sel):
        return todo
    own = tc[sel]
    rr = np.mean([d2(c, P[own[:, i]], M[own[:, i]]) for i in range(3)], axis=0)
    good = index.closer_than(c, rr, own) < 0
    g = sel[good] + start
    q[g], r2[g], ok[g] = c[good], rr[good], True
    done = np.zeros(len(tc), dtype=bool)
    done[sel[good]] = True
    return todo[~done[todo]]

def _wedge_cos(topo: Topology, q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """cos of the angle at a between q and b in M_a, for node index arrays a, b."""
    P, M = topo.P, topo.M
    u, v = q - P[a], P[b] - P[a]
    Mv = np.einsum("kij,kj->ki", M[a], v)
    num = np.einsum("ki,ki->k", u, Mv)
    den = np.sqrt(np.maximum(d2(q, P[a], M[a]) * np.einsum("ki,ki->k", v, Mv), 1e-300))
    return num / den

def _check_vertex_wedges(topo: Topology, report: Report, q: np.ndarray, ok: np.ndarray) -> None:
    """Each accepted Voronoi vertex lies in wedge(v1, v2) of every pair of its owners (cosine >= -TIE)."""
    T = topo.T
    idx = np.flatnonzero(ok)
    bad = np.zeros(len(T), dtype=bool)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        a, b = T[idx, i], T[idx, j]
        bad[idx] |= (_wedge_cos(topo, q[idx], a, b) < -TIE) | (_wedge_cos(topo, q[idx], b, a) < -TIE)
    report.add_many("delaunay.wedge", bad,
                         lambda i: f"Voronoi vertex of triangle {i} {ids_tuple(T[i])} is not wedged",
                         lambda i: q[i], lambda i: (i,))

def _bisector_on_curve(topo: Topology, domain, k: np.ndarray) -> np.ndarray:
    """Points of curve edges k where d_a = d_b (bisection on the exact curve)."""
    P, M, E, EC, EP = topo.P, topo.M, topo.E, topo.EC, topo.EP
    out = np.full((len(k), 2), np.nan)
    for c in np.unique(EC[k]):
        sel = np.flatnonzero(EC[k] == c)
        kk = k[sel]
        a, b = E[kk, 0], E[kk, 1]
        lo, hi = EP[kk, 0].copy(), EP[kk, 1].copy()
        curve = domain.curves[int(c)]
        for _ in range(52):
            mid = 0.5 * (lo + hi)
            z = np.asarray(curve.point(mid), dtype=float).reshape(-1, 2)
            g = d2(z, P[a], M[a]) - d2(z, P[b], M[b])
            neg = g < 0
            lo, hi = np.where(neg, mid, lo), np.where(neg, hi, mid)
        out[sel] = np.asarray(curve.point(0.5 * (lo + hi)), dtype=float).reshape(-1, 2)
    return out

def _check_arc_wedges(topo: Topology, index: SiteIndex, domain, report: Report,
                      q: np.ndarray, ok: np.ndarray) -> None:
    """Where a wedge boundary line of (a, b) meets the bisector between the arc's ends."""
    P, M = topo.P, topo.M
    en, et = topo.edge_nodes, topo.edge_tri
    t0ok = ok[et[:, 0]]
    interior = (topo.edge_count == 2) & t0ok & ok[np.maximum(et[:, 1], 0)]
    boundary = (topo.edge_count == 1) & t0ok & np.isin(topo.edge_key, topo.curve_key)
    end1 = q[et[:, 0]].copy()
    end2 = np.full_like(end1, np.nan)
    end2[interior] = q[et[interior, 1]]
    bidx = np.flatnonzero(boundary)
    if len(bidx):
        ck = np.searchsorted(np.sort(topo.curve_key), topo.edge_key[bidx])
        corder = np.argsort(topo.curve_key, kind="stable")
        end2[bidx] = _bisector_on_curve(topo, domain, corder[ck])
    sel = np.flatnonzero(interior | boundary)
    if not len(sel):
        return
    a, b = en[sel, 0], en[sel, 1]
    pa, pb, Ma, Mb = P[a], P[b], M[a], M[b]
    pts = []
    for o, g in ((pa, np.einsum("kij,kj->ki", Ma, pb - pa)), (pb, np.einsum("kij,kj->ki", Mb, pa - pb))):
        n = np.stack([-g[:, 1], g[:, 0]], axis=1)                    # along the wedge boundary
        da, db = o - pa, o - pb
        A = d2(n, 0.0, Ma) - d2(n, 0.0, Mb)
        B = np.einsum("ki,kij,kj->k", n, Ma, da) - np.einsum("ki,kij,kj->k", n, Mb, db)
        C = d2(da, 0.0, Ma) - d2(db, 0.0, Mb)
        disc = B * B - A * C
        with np.errstate(invalid="ignore", divide="ignore"):
            sq = np.sqrt(disc)
            qq = -(B + np.where(B < 0, -sq, sq))
            for s in (qq / A, C / qq):
                s = np.where(disc >= 0, s, np.nan)
                pts.append(o + s[:, None] * n)
    Z = np.stack(pts, axis=1)                                          # (k, 4, 2)
    e1, e2 = end1[sel], end2[sel]
    chord = e2 - e1
    L2 = np.einsum("ki,ki->k", chord, chord)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.einsum("kmi,ki->km", Z - e1[:, None], chord) / L2[:, None]
        finite = np.all(np.isfinite(Z), axis=2)
        between = finite & (t > 1e-6) & (t < 1 - 1e-6)
    owned = np.zeros(between.shape, dtype=bool)       # no site nearer than a and b

    def own(ki: np.ndarray, mi: np.ndarray) -> None:
        if not len(ki):
            return
        z = Z[ki, mi]
        owners = np.column_stack([a[ki], b[ki]])
        owned[ki, mi] = index.closer_than(z, d2(z, P[a[ki]], Ma[ki]), owners) < 0

    own(*np.nonzero(between))
    on_arc = owned & between
    # the other point of each line met by the arc (mi ^ 1: the same line's other root)
    ki, mi = np.nonzero(on_arc)
    partner = finite[ki, mi ^ 1] & ~between[ki, mi ^ 1]
    own(ki[partner], mi[partner] ^ 1)
    # A conic meets a wedge line at most twice, and an arc whose ends are both inside the
    # wedge crosses each of its lines an even number of times: it leaves through a line where
    # it meets it between its ends and the line's other point is on the Voronoi edge of a and b
    # too (owned; it may project beyond the chord where the arc bulges).  A point whose partner
    # has a nearer site lies on another branch of the bisector (campaign seed 89: beyond the
    # boundary curve, where the mesh has no site to own it, on three boundary arcs of a
    # 4,937:1 layer).  An end beyond a wedge line (a boundary arc's curve point, or a vertex
    # the vertex test reports too) puts the arc's part next to it outside the wedge.
    end_out = np.zeros(len(sel), dtype=bool)
    outer_end = np.full((len(sel), 2), np.nan)
    for o, other in ((a, b), (b, a)):
        for e in (e1, e2):
            with np.errstate(invalid="ignore"):
                out = np.isfinite(e).all(axis=1) & (_wedge_cos(topo, e, o, other) < -TIE)
            end_out |= out
            outer_end[out] = e[out]
    # per line (columns 0-1 through a, 2-3 through b): both of its points owned
    both = np.repeat(owned.reshape(len(sel), 2, 2).all(axis=2), 2, axis=1)
    k_bad, m_bad = np.nonzero(on_arc & both)
    bad = np.zeros(len(en), dtype=bool)
    where = np.full((len(en), 2), np.nan)
    bad[sel[end_out]] = True
    where[sel[end_out]] = outer_end[end_out]
    bad[sel[k_bad]] = True
    where[sel[k_bad]] = Z[k_bad, m_bad]
    report.add_many("delaunay.wedge", bad,
                 lambda i: f"Voronoi arc of edge {ids_tuple(en[i])} leaves wedge({en[i][0]}, {en[i][1]})",
                 lambda i: where[i], lambda i: tuple(en[i]))
