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
from .curve_edges import CurveEdgeRegistry, key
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
    comp_region = np.full(ncomp, -2, dtype=np.int64)
    d = domain
    tk, ik = np.nonzero(tri.C[live])
    for tl, i in zip(tk, ik):
        t = live[tl]
        a, b = int(tri.T[t, (i + 1) % 3]), int(tri.T[t, (i + 2) % 3])
        e = edges.get(key(a, b))
        if e is None:
            continue
        # the triangle is to the left of a -> b (counter-clockwise)
        left = (a == e.a)
        reg = int(d.piece_left_region[e.piece] if left else d.piece_right_region[e.piece])
        c = label[tl]
        if comp_region[c] == -2:
            comp_region[c] = reg
        elif comp_region[c] != reg:
            raise RefinementError(f"inconsistent region labels around curve {e.curve}")
    comp_region[comp_region == -2] = -1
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
