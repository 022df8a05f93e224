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


def sqrt_spd(M: np.ndarray) -> np.ndarray:
    """Symmetric square roots of SPD 2x2 tensors (closed form)."""
    det = np.sqrt(np.maximum(M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0], 0.0))
    tr = M[:, 0, 0] + M[:, 1, 1]
    s = np.sqrt(tr + 2.0 * det)
    out = M.copy()
    out[:, 0, 0] += det
    out[:, 1, 1] += det
    return out / s[:, None, None]


def flip_candidates(tri: DualTriangulation, ids: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """(triangles, edge indices) whose opposite site lies in the averaged-metric
    circumcircle, for the live triangles ``ids``; curve and hull edges are never candidates."""
    T, N, C = tri.T[ids], tri.N[ids], tri.C[ids]
    listed = np.zeros(tri.m, dtype=bool)
    listed[ids] = True
    ts, es = [], []
    for i in range(3):
        # an edge between two listed triangles is tested once, from the smaller id
        sel = (N[:, i] >= 0) & ~C[:, i]
        sel[sel] = ~listed[N[sel, i]] | (ids[sel] < N[sel, i])
        t, u = ids[sel], N[sel, i]
        p, a, b = T[sel, i], T[sel, (i + 1) % 3], T[sel, (i + 2) % 3]
        w = tri.T[u].sum(axis=1) - a - b
        F = sqrt_spd(0.25 * (tri.M[p] + tri.M[a] + tri.M[b] + tri.M[w]))
        d = tri.P[w]
        f00, f01, f11 = F[:, 0, 0], F[:, 0, 1], F[:, 1, 1]
        mapped = []
        for v in (p, a, b):
            x, y = (tri.P[v] - d).T
            mapped.append((f00 * x + f01 * y, f01 * x + f11 * y))
        (ax, ay), (bx, by), (cx, cy) = mapped
        ra, rb, rc = ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy
        det = ra * (bx * cy - by * cx) - rb * (ax * cy - ay * cx) + rc * (ax * by - ay * bx)
        # (relative to w, the flipped triangles (p, a, w) and (p, w, b) must be proper)
        convex = (ax * by - ay * bx > 0) & (cx * ay - cy * ax > 0)
        hit = (det > 1e-12 * (ra + rb + rc) ** 2) & convex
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
