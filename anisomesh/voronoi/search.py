"""Sound nearest-site queries under per-site metrics.

Sites are grouped in buckets of similar tensors (their log-tensors quantised).  Each bucket B
has a reference tensor M_B with deformation F_B and the bound ``c_B`` = the smallest
eigenvalue of ``M_B^-1/2 M_w M_B^-1/2`` over its sites w, so that

    d_w(q)^2 = (q-w)^T M_w (q-w) >= c_B |F_B (q-w)|^2        for every site w of B.

A k-d tree of the bucket's sites in F_B-mapped coordinates, queried with radius
``sqrt(r2 / c_B)``, therefore misses no site with ``d_w(q)^2 < r2``, and for a constant
metric the ball is exact.  Candidates are then tested exactly.
"""
from __future__ import annotations

from typing import List, Tuple

import numpy as np
from scipy.spatial import cKDTree

from .predicates import dist2

#: width of the log-tensor cells that make a bucket (a factor of about 2 in sizes)
LOG_STEP = 0.7


def _sym_fn(M: np.ndarray, fn) -> np.ndarray:
    w, U = np.linalg.eigh(M)
    return np.einsum("...ij,...j,...kj->...ik", U, fn(w), U)


class SiteIndex:
    """k-d trees over sites bucketed by similar metric tensors."""

    def __init__(self, P: np.ndarray, M: np.ndarray):
        self.P, self.M = P, M
        self.buckets: List[Tuple[np.ndarray, np.ndarray, float, cKDTree, np.ndarray, np.ndarray]] = []
        if not len(P):
            return
        L = _sym_fn(M, np.log)
        key = np.floor(np.stack([L[:, 0, 0], L[:, 0, 1], L[:, 1, 1]], axis=1) / LOG_STEP).astype(np.int64)
        _, label = np.unique(key, axis=0, return_inverse=True)
        label = label.reshape(-1)
        order = np.argsort(label, kind="stable")
        bounds = np.flatnonzero(np.diff(label[order])) + 1
        for ids in np.split(order, bounds):
            MB = _sym_fn(L[ids].mean(axis=0), np.exp)
            FB = _sym_fn(MB, np.sqrt)
            FBi = _sym_fn(MB, lambda w: 1.0 / np.sqrt(w))
            S = np.einsum("ij,njk,kl->nil", FBi, M[ids], FBi)
            c = float(np.linalg.eigvalsh(S)[:, 0].min())
            Q = P[ids] @ FB.T
            lo, hi = P[ids].min(axis=0), P[ids].max(axis=0)
            self.buckets.append((ids, FB, c, cKDTree(Q), lo, hi))

    def pairs_within(self, q: np.ndarray, r2: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """All (query index, site id) with ``d_site(q)^2 < r2[query]`` (site's own metric)."""
        out_q, out_w = [], []
        r2 = np.maximum(np.asarray(r2, dtype=float), 0.0)
        for ids, FB, c, tree, lo, hi in self.buckets:
            radius = np.sqrt(r2 / c) * (1 + 1e-12)
            # Euclidean reach of the mapped ball: |x| <= |F_B^-1| |F_B x|
            reach = radius / np.sqrt(np.linalg.eigvalsh(FB.T @ FB)[0])
            near = np.flatnonzero((q[:, 0] >= lo[0] - reach) & (q[:, 0] <= hi[0] + reach) &
                                  (q[:, 1] >= lo[1] - reach) & (q[:, 1] <= hi[1] + reach))
            if len(near) > 64:
                near = near[self._near_cells(ids, q[near], float(reach[near].max()))]
            if not len(near):
                continue
            # all pairs within the largest radius at once (C loop), then the exact test
            pairs = cKDTree(q[near] @ FB.T).sparse_distance_matrix(
                tree, float(radius[near].max()), output_type="ndarray")
            if not len(pairs):
                continue
            qi = near[pairs["i"]]
            w = ids[pairs["j"]]
            close = dist2(q[qi], self.P[w], self.M[w]) < r2[qi]
            out_q.append(qi[close])
            out_w.append(w[close])
        if not out_q:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        return np.concatenate(out_q), np.concatenate(out_w)

    def _near_cells(self, ids: np.ndarray, q: np.ndarray, reach: float) -> np.ndarray:
        """Mask of the queries within ``reach`` (Euclidean, up to a cell) of a site of ``ids``.

        A bucket's bounding box can span the domain (a bucket of a long thin shock band); an
        occupancy grid of cells of side ``reach``, dilated by one cell, keeps only the
        queries next to its sites.
        """
        origin = self.P[ids].min(axis=0)
        cs = np.floor((self.P[ids] - origin) / reach).astype(np.int64)
        nx, ny = int(cs[:, 0].max()) + 3, int(cs[:, 1].max()) + 3
        if nx * ny > 16_000_000:
            return np.ones(len(q), dtype=bool)
        occ = np.zeros((nx, ny), dtype=bool)
        occ[cs[:, 0] + 1, cs[:, 1] + 1] = True
        grown = occ.copy()
        grown[1:] |= occ[:-1]
        grown[:-1] |= occ[1:]
        occ = grown.copy()
        occ[:, 1:] |= grown[:, :-1]
        occ[:, :-1] |= grown[:, 1:]
        cq = np.floor((q - origin) / reach).astype(np.int64) + 1
        inside = (cq[:, 0] >= 0) & (cq[:, 0] < nx) & (cq[:, 1] >= 0) & (cq[:, 1] < ny)
        hit = np.zeros(len(q), dtype=bool)
        hit[inside] = occ[cq[inside, 0], cq[inside, 1]]
        return hit

    def any_closer(self, q: np.ndarray, r2: np.ndarray, owners: np.ndarray, rel: float = 1e-9) -> np.ndarray:
        """For each query point, is some site other than its ``owners`` closer than r2?

        ``q`` (k,2), ``r2`` (k,) squared metric radii, ``owners`` (k,m) site ids excluded.
        A site counts when ``d_w(q)^2 < r2 (1 - rel)``.
        """
        hit = np.zeros(len(q), dtype=bool)
        if not len(q):
            return hit
        qi, w = self.pairs_within(q, np.asarray(r2) * (1.0 - rel))
        mine = (owners[qi] == w[:, None]).any(axis=1)
        hit[qi[~mine]] = True
        return hit
