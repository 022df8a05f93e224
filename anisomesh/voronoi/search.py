"""Sound nearest-site queries under per-site metrics.

``d_w(q)^2 = (q-w)^T M_w (q-w) >= lam_min(M_w) |q-w|^2``, so a site can be closer than a
metric radius r only within Euclidean distance ``r / sqrt(lam_min)``.  Sites are grouped in
buckets of lam_min within a factor 2 and each bucket gets its own k-d tree, queried with its
own radius: no site is missed, and coarse sites are not searched with the fine sites' radius.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .predicates import dist2


class SiteIndex:
    """k-d trees over sites bucketed by their smallest metric eigenvalue."""

    def __init__(self, P: np.ndarray, M: np.ndarray):
        self.P, self.M = P, M
        tr = M[:, 0, 0] + M[:, 1, 1]
        det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
        lam_min = 0.5 * tr - np.sqrt(np.maximum(0.25 * tr * tr - det, 0.0))
        lam_min = np.maximum(lam_min, 1e-300)
        level = np.floor(np.log2(lam_min)).astype(np.int64)
        self.buckets = []
        for lv in np.unique(level):
            ids = np.flatnonzero(level == lv)
            self.buckets.append((ids, float(lam_min[ids].min()), cKDTree(P[ids])))

    def any_closer(self, q: np.ndarray, r2: np.ndarray, owners: np.ndarray, rel: float = 1e-9) -> np.ndarray:
        """For each query point, is some site other than its ``owners`` closer than r2?

        ``q`` (k,2), ``r2`` (k,) squared metric radii, ``owners`` (k,m) site ids excluded.
        A site counts when ``d_w(q)^2 < r2 (1 - rel)``.
        """
        hit = np.zeros(len(q), dtype=bool)
        if not len(q):
            return hit
        for ids, lam, tree in self.buckets:
            radius = np.sqrt(np.maximum(r2, 0.0) / lam) * (1 + 1e-12)
            lists = tree.query_ball_point(q, radius)
            lens = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))
            if not lens.sum():
                continue
            qi = np.repeat(np.arange(len(q)), lens)
            w = ids[np.concatenate([np.asarray(x, dtype=np.int64) for x in lists if len(x)])]
            mine = (owners[qi] == w[:, None]).any(axis=1)
            qi, w = qi[~mine], w[~mine]
            close = dist2(q[qi], self.P[w], self.M[w]) < r2[qi] * (1.0 - rel)
            hit[qi[close]] = True
        return hit
