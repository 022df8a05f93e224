"""Regions of the dual: flood fill across non-curve edges, labelled by the curve edges.

A connected set of live triangles that no curve edge separates lies in one region of the
PRCG; the side of any curve edge it touches names the region (``piece_left_region`` /
``piece_right_region`` of the piece, by the edge's direction).  A set touching no curve
edge is outside (-1): holes, the outside of the boundary, the frame (docs/design.md
sections 3.6, 3.8).
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..errors import RefinementError
from .curve_edges import CurveEdgeRegistry
from .triangulation import DualTriangulation


def classify(tri: DualTriangulation, edges: CurveEdgeRegistry, domain) -> np.ndarray:
    """Region of each triangle slot of ``tri`` (-1: outside, or not live), by flood fill across
    the edges that are not curve edges of ``edges``; ``domain`` gives the pieces' regions."""
    live = tri.live_ids()
    index = np.full(tri.m, -1, dtype=np.int64)
    index[live] = np.arange(len(live))
    nb = tri.N[live]
    open_ = (nb >= 0) & ~tri.C[live]
    rows = np.repeat(np.arange(len(live)), 3)[open_.ravel()]
    cols = index[nb[open_]]
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(live), len(live)))
    ncomp, label = connected_components(graph, directed=False)
    comp_region = np.full(ncomp, -1, dtype=np.int64)
    tk, ik = np.nonzero(tri.C[live])
    t = live[tk]
    a, b = tri.T[t, (ik + 1) % 3], tri.T[t, (ik + 2) % 3]
    # the registry's edge of each curve side (by one integer key per side; a side whose
    # sites are no registered edge names no region)
    es = list(edges.values())
    if len(tk) and es:
        ends = np.asarray([(e.a, e.b) for e in es], dtype=np.int64)
        span = int(max(ends.max(), a.max(), b.max())) + 1
        want = np.minimum(ends[:, 0], ends[:, 1]) * span + np.maximum(ends[:, 0], ends[:, 1])
        order = np.argsort(want)
        side = np.minimum(a, b) * span + np.maximum(a, b)
        j = order[np.clip(np.searchsorted(want, side, sorter=order), 0, len(want) - 1)]
        has = want[j] == side
        tk, a, j = tk[has], a[has], j[has]
        piece = np.asarray([e.piece for e in es], dtype=np.int64)[j]
        # the triangle is to the left of a -> b (counter-clockwise)
        left = a == ends[j, 0]
        d = domain
        reg = np.where(left, np.asarray(d.piece_left_region, dtype=np.int64)[piece],
                       np.asarray(d.piece_right_region, dtype=np.int64)[piece])
        c = label[tk]
        # each component takes the region of its first curve side; every other side must agree
        comps, first = np.unique(c, return_index=True)
        comp_region[comps] = reg[first]
        wrong = np.flatnonzero(reg != comp_region[c])
        if len(wrong):
            raise RefinementError(f"inconsistent region labels around curve {es[j[wrong[0]]].curve}")
    regions = np.full(tri.m, -1, dtype=np.int64)
    regions[live] = comp_region[label]
    return regions


def drop_outside(tri: DualTriangulation, edges: CurveEdgeRegistry, domain) -> None:
    """Kill the triangles :func:`classify` puts outside the domain (holes, the outside of the
    boundary, the frame); their neighbours and sites lose the links to them."""
    regions = classify(tri, edges, domain)
    live = tri.live_ids()
    out = live[regions[live] < 0]
    tri.alive[out] = False
    nb = tri.N[: tri.m]
    dead = (nb >= 0) & ~tri.alive[np.maximum(nb, 0)]
    tri.N[: tri.m][dead] = -1
    # sites whose triangle went get the first live triangle around them (vectorised:
    # assigning in reverse order makes the first occurrence win)
    vt = tri.vert_tri[: tri.n]
    gone = (vt >= 0) & ~tri.alive[np.maximum(vt, 0)]
    vt[gone] = -1
    live = tri.live_ids()
    order = np.repeat(live, 3)[::-1]
    verts = tri.T[live].ravel()[::-1]
    first = np.full(tri.n, -1, dtype=np.int64)
    first[verts] = order
    vt[vt < 0] = first[vt < 0]
