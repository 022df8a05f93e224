"""Lawson flips toward the dual of the anisotropic Voronoi diagram, in vectorised rounds.

The criterion is the in-circle test in the averaged metric of the quadrilateral's four sites:
one consistent order between the two diagonals of each quadrilateral, so flipping cannot
cycle on a quadrilateral (the exact anisotropic test can call both diagonals non-dual, and
cycled on rotating metrics).  It needs only the sites, so each round flips a set of disjoint
quadrilaterals at once, before any Voronoi vertex is computed.
"""
from __future__ import annotations

from typing import Iterable, Tuple

import numpy as np

from .triangulation import DualTriangulation


def flip_candidates(tri: DualTriangulation, ids: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """(triangles, edge indices) whose opposite site lies in the averaged-metric
    circumcircle, for the live triangles ``ids``; curve and hull edges are never candidates.

    The in-circle determinant is taken in the plane, with the lifted values measured in the
    sum ``S`` of the four tensors: mapping by ``S^(1/2)`` multiplies the determinant by
    ``sqrt(det S) > 0`` and keeps orientations, so no square root of a tensor is needed.
    """
    px, py = tri.P[:, 0], tri.P[:, 1]
    ma, mb, mc = tri.M[:, 0, 0], tri.M[:, 0, 1], tri.M[:, 1, 1]
    T, N, C = tri.T[ids], tri.N[ids], tri.C[ids]
    listed = np.zeros(tri.m, dtype=bool)
    listed[ids] = True
    ts, es = [], []
    for i in range(3):
        # an edge between two listed triangles is tested once, from the smaller id
        Ni = N[:, i]
        sel = (Ni >= 0) & ~C[:, i]
        sel[sel] = ~listed[Ni[sel]] | (ids[sel] < Ni[sel])
        k = np.flatnonzero(sel)
        t, u = ids[k], Ni[k]
        p, a, b = T[k, i], T[k, (i + 1) % 3], T[k, (i + 2) % 3]
        w = tri.T[u].sum(axis=1) - a - b
        s00 = ma[p] + ma[a] + ma[b] + ma[w]
        s01 = mb[p] + mb[a] + mb[b] + mb[w]
        s11 = mc[p] + mc[a] + mc[b] + mc[w]
        dx, dy = px[w], py[w]
        ax, ay = px[p] - dx, py[p] - dy
        bx, by = px[a] - dx, py[a] - dy
        cx, cy = px[b] - dx, py[b] - dy
        ra = s00 * ax * ax + 2.0 * s01 * ax * ay + s11 * ay * ay
        rb = s00 * bx * bx + 2.0 * s01 * bx * by + s11 * by * by
        rc = s00 * cx * cx + 2.0 * s01 * cx * cy + s11 * cy * cy
        # (relative to w, the flipped triangles (p, a, w) and (p, w, b) must be proper)
        o_pa, o_bp = ax * by - ay * bx, cx * ay - cy * ax
        det = ra * (bx * cy - by * cx) + rb * o_bp + rc * o_pa
        root = np.sqrt(np.maximum(s00 * s11 - s01 * s01, 0.0))
        hit = (det * root > 1e-12 * (ra + rb + rc) ** 2) & (o_pa > 0) & (o_bp > 0)
        ts.append(t[hit])
        es.append(np.full(int(hit.sum()), i, dtype=np.int64))
    return np.concatenate(ts), np.concatenate(es)


def flip_rounds(tri: DualTriangulation, ids: Iterable[int], rounds: int) -> int:
    """Flip from the triangles ``ids`` outward for at most ``rounds`` rounds; returns the
    number of flips.  A candidate flips in a round when it is the first to claim both of
    its triangles (the others wait for the next round)."""
    ids = np.asarray(list(ids) if not isinstance(ids, np.ndarray) else ids, dtype=np.int64)
    flips = 0
    for _ in range(rounds):
        t, i = flip_candidates(tri, ids[tri.alive[ids]])
        if not len(t):
            break
        u = tri.N[t, i]
        k = np.arange(len(t))
        first = np.full(tri.m, len(t), dtype=np.int64)
        np.minimum.at(first, np.concatenate([t, u]), np.concatenate([k, k]))
        go = (first[t] == k) & (first[u] == k)
        made = tri.flip_many(t[go], i[go])
        flips += len(made)
        if not len(made):
            break
        ids = np.unique(np.concatenate([made.ravel(), t[~go], u[~go]]))   # waiting ones once
    return flips
