"""Exact anisotropic nearest-site search of the verifier (:class:`SiteIndex`).

Each site w measures ``d_w(q)^2 = (q - w)^T M_w (q - w)``.  The search prunes with
``d_w(q)^2 >= (q - w)^T B (q - w)``: sites are grouped in buckets of similar tensors (size,
anisotropy and direction), B is a tensor below every tensor of the bucket (Loewner order),
and each bucket's KD-tree, built in coordinates where B is the identity, is queried with
radius r, so no closer site is ever missed and few farther ones are looked at.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import List, Tuple

import numpy as np
from scipy.spatial import cKDTree

from .tensors import TIE, d2, generalised_eigenvalues, smallest_eigenvalue, sqrt_spd

#: queries per chunk of the nearest-site search
QUERY_CHUNK = 20000

#: relative rounding allowance of the transformed coordinates of :class:`SiteIndex` (a few
#: ulps of the offset from the bucket's centre, times the norm of the transform)
_ROUNDING = 8 * np.finfo(float).eps


#: a bucket of sites is split by the anisotropy and direction of its tensors when it has at
#: least twice this many sites and its bound tensor makes the search look at more than
#: ``SPLIT_EXCESS`` times the ideal area; split parts below this size are searched together
MIN_BUCKET = 256
SPLIT_EXCESS = 4.0


def _shape_keys(M: np.ndarray) -> np.ndarray:
    """Key per tensor: ``floor(log2 lam_max / lam_min)`` and the direction of the fine axis in
    bins about ``1 / sqrt(ratio)`` wide, within which stretched tensors bound each other
    within a small factor."""
    a, b, c = M[:, 0, 0], M[:, 0, 1], M[:, 1, 1]
    lam_min = smallest_eigenvalue(M)
    ratio_level = np.maximum(np.floor(np.log2((a + c - lam_min) / lam_min)), 0.0)
    bins = np.where(ratio_level < 2, 1.0, np.ceil(0.5 * np.pi * np.exp2(0.5 * ratio_level)))
    theta = np.mod(0.5 * np.arctan2(2.0 * b, a - c), np.pi)
    angle_bin = np.minimum(np.floor(theta / np.pi * bins), bins - 1)
    return np.column_stack([ratio_level, angle_bin]).astype(np.int64)


#: a split bucket's parts are also cut by a grid of this many cells across its extent, so
#: that one part does not hold distant sites of alike tensors (opposite sides of a ring)
SPLIT_CELLS = 4


def _cells(P: np.ndarray) -> np.ndarray:
    """Grid cell (column, row) of each point on ``SPLIT_CELLS`` cells across the points' extent."""
    lo = P.min(axis=0)
    side = float((P.max(axis=0) - lo).max()) / SPLIT_CELLS
    if not side > 0:
        return np.zeros((len(P), 2), dtype=np.int64)
    return np.minimum(np.floor((P - lo) / side), SPLIT_CELLS - 1).astype(np.int64)


def _groups(keys: np.ndarray) -> List[np.ndarray]:
    """Indices grouped by equal key rows (groups in key order, indices increasing)."""
    _, group = np.unique(keys.reshape(len(keys), -1), axis=0, return_inverse=True)
    group = group.reshape(-1)
    order = np.argsort(group, kind="stable")
    return np.split(order, np.flatnonzero(np.diff(group[order])) + 1)


@dataclass
class _Bucket:
    """Sites searched in the coordinates ``X = (P - centre) G``, where ``G^T G = B`` and
    ``B <= M_w`` (Loewner order) for every site w of the bucket."""

    ids: np.ndarray
    centre: np.ndarray
    G: np.ndarray
    tree: cKDTree
    lo: np.ndarray          # bounding box of the transformed sites
    hi: np.ndarray
    slack: float            # rounding allowance per unit of |offset from the centre|
    reach: float            # largest |P - centre| of the bucket
    sigma_min: float        # sqrt(lam_min(B)): |G v| >= sigma_min |v|


class SiteIndex:
    """Exact anisotropic proximity queries over sites that each measure in their own metric.

    ``candidates(Q, r2)`` returns every (query, site) pair with ``d_site(q)^2 < r2[query]``
    and ``nearest(Q)`` the site minimising ``d_site(q)``; both equal brute force over all
    sites.  Each bucket of sites has a tensor B with ``M_w >= B`` for all its sites, so
    ``d_w(q)^2 >= (q - w)^T B (q - w) = |G (q - w)|^2``: a KD-tree over ``G (w - centre)``
    queried with radius ``sqrt(r2)`` (plus a rounding allowance) misses no closer site.
    B is the better (larger determinant) of ``min lam_min I`` and ``c T``, T the mean of the
    bucket's tensors and c their smallest generalised eigenvalue against T.

    Buckets: sites with ``floor(log2 lam_min)`` equal; one whose B searches more than
    ``SPLIT_EXCESS`` times the area its sites' own tensors would (median over its sites:
    stretched tensors that turn) is split by anisotropy and direction (:func:`_shape_keys`)
    and by place (:func:`_cells`).
    Under a 300:1 constant metric the Euclidean radius ``r / sqrt(lam_min)`` alone looked at
    about 300 sites per query, B at a handful.  Queries are sent only to the buckets whose
    transformed bounding box they can reach.
    """

    def __init__(self, points: np.ndarray, metrics: np.ndarray):
        self.P = np.asarray(points, dtype=float)
        self.M = np.asarray(metrics, dtype=float)
        lam_min = smallest_eigenvalue(self.M)
        self.buckets: List[_Bucket] = []
        for ids in _groups(np.floor(np.log2(lam_min))):
            B, excess = self._bound(ids, lam_min)
            if len(ids) < 2 * MIN_BUCKET or excess <= SPLIT_EXCESS:
                self.buckets.append(self._bucket(ids, B))
                continue
            parts = _groups(np.column_stack([_shape_keys(self.M[ids]), _cells(self.P[ids])]))
            rest = np.sort(np.concatenate([ids[k] for k in parts if len(k) < MIN_BUCKET] + [ids[:0]]))
            for k in parts:
                if len(k) >= MIN_BUCKET:
                    self.buckets.append(self._bucket(ids[k], self._bound(ids[k], lam_min)[0]))
            if len(rest):
                self.buckets.append(self._bucket(rest, self._bound(rest, lam_min)[0]))

    def _bound(self, ids: np.ndarray, lam_min: np.ndarray) -> Tuple[np.ndarray, float]:
        """The bucket tensor B of sites ``ids`` and its search-area excess (median over the
        sites of ``sqrt(det M_w / det B)``)."""
        Mb = self.M[ids]
        T = Mb.mean(axis=0)
        scale = float(np.abs(T).max())                      # scale-free generalised eigenvalues
        c = float(generalised_eigenvalues(T / scale, Mb / scale)[0].min()) * (1.0 - 1e-9)
        iso = float(lam_min[ids].min()) * (1.0 - 1e-9)
        B = c * T if c * c * (T[0, 0] * T[1, 1] - T[0, 1] ** 2) > iso * iso else iso * np.eye(2)
        scale = float(np.abs(B).max())
        lo, hi = generalised_eigenvalues(B / scale, Mb / scale)
        return B, float(np.median(np.sqrt(lo * hi)))

    def _bucket(self, ids: np.ndarray, B: np.ndarray) -> _Bucket:
        G = sqrt_spd(B)
        centre = self.P[ids].mean(axis=0)
        off = self.P[ids] - centre
        X = off @ G
        return _Bucket(ids, centre, G, cKDTree(X), X.min(axis=0), X.max(axis=0),
                       _ROUNDING * float(np.linalg.norm(G, 2)), float(np.hypot(*off.T).max()),
                       float(np.sqrt(smallest_eigenvalue(B))))

    def candidates(self, Q: np.ndarray, r2: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All (query index, site index, d2) with d2 = d_site(q)^2 < r2[query].

        Queries go in chunks of similar r2 (sorted); a KD-tree over a chunk's queries gives
        each bucket the queries within ``reach + r_max / sqrt(lam_min(B))`` of its centre
        (Euclidean: ``|G v| >= sqrt(lam_min(B)) |v|``), which its transformed bounding box
        then filters exactly, so a bucket costs in proportion to the queries near it.
        """
        Q = np.asarray(Q, dtype=float).reshape(-1, 2)
        r2 = np.broadcast_to(np.asarray(r2, dtype=float), (len(Q),))
        valid = np.flatnonzero(np.isfinite(r2) & (r2 > 0) & np.all(np.isfinite(Q), axis=1))
        valid = valid[np.argsort(r2[valid], kind="stable")]
        out_q, out_s, out_d = [], [], []
        for start in range(0, len(valid), QUERY_CHUNK):
            qc = valid[start:start + QUERY_CHUNK]
            Qc, rc = Q[qc], r2[qc]
            rad_max = math.sqrt(float(rc.max())) * (1 + 1e-9)
            qtree = cKDTree(Qc)
            for b in self.buckets:
                far = (b.reach + rad_max / b.sigma_min) * (1 + 1e-6)
                k = np.asarray(qtree.query_ball_point(b.centre, far), dtype=np.int64)
                if not len(k):
                    continue
                off = Qc[k] - b.centre
                Y = off @ b.G
                rad = np.sqrt(rc[k]) * (1 + 1e-9) + b.slack * (b.reach + np.hypot(*off.T))
                gap = np.maximum(np.maximum(b.lo - Y, Y - b.hi), 0.0)
                near = np.flatnonzero(np.einsum("ki,ki->k", gap, gap) <= rad * rad)
                if len(near):                 # counts first: lists only for queries with hits
                    near = near[b.tree.query_ball_point(Y[near], rad[near], return_length=True) > 0]
                if not len(near):
                    continue
                hits = b.tree.query_ball_point(Y[near], rad[near])
                lens = np.fromiter((len(h) for h in hits), dtype=np.int64, count=len(hits))
                total = int(lens.sum())
                qi = np.repeat(qc[k[near]], lens)
                si = b.ids[np.fromiter(itertools.chain.from_iterable(hits), dtype=np.int64, count=total)]
                dist2 = d2(Q[qi], self.P[si], self.M[si])
                keep = dist2 < r2[qi]
                out_q.append(qi[keep])
                out_s.append(si[keep])
                out_d.append(dist2[keep])
        if not out_q:
            z = np.zeros(0, dtype=np.int64)
            return z, z.copy(), np.zeros(0)
        return np.concatenate(out_q), np.concatenate(out_s), np.concatenate(out_d)

    def nearest(self, Q: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """(site index, d2) of the site nearest to each query in its own metric."""
        Q = np.asarray(Q, dtype=float).reshape(-1, 2)
        ub = np.full(len(Q), np.inf)
        for b in self.buckets:                  # an upper bound: the nearest in B's coordinates
            _, j = b.tree.query((Q - b.centre) @ b.G, k=1)
            ub = np.minimum(ub, d2(Q, self.P[b.ids[j]], self.M[b.ids[j]]))
        qi, si, dist2 = self.candidates(Q, ub * (1 + 1e-12) + 1e-300)
        order = np.lexsort((si, dist2, qi))
        qi, si, dist2 = qi[order], si[order], dist2[order]
        first = np.ones(len(qi), dtype=bool)
        first[1:] = qi[1:] != qi[:-1]
        best_s = np.full(len(Q), -1, dtype=np.int64)
        best_d = np.full(len(Q), np.inf)
        best_s[qi[first]] = si[first]
        best_d[qi[first]] = dist2[first]
        return best_s, best_d

    def near_hull(self, hulls: np.ndarray, R: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Every (hull index, site index) such that some point z of the convex hull of
        ``hulls[i]`` (m points) may have ``d_site(z) < R[i]``: a superset, never missing one.

        For a site w of a bucket, ``d_w(z) >= |G (z - w)|``; in G's coordinates the hull lies
        in the ball about its points' centroid Yc reaching its farthest point, so only sites
        with ``|G w - Yc| < R + that radius`` can qualify (plus the rounding allowance).
        """
        H = np.asarray(hulls, dtype=float)
        R = np.broadcast_to(np.asarray(R, dtype=float), (len(H),))
        out_q, out_s = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
        for b in self.buckets:
            off = H - b.centre
            Y = off @ b.G
            Yc = Y.mean(axis=1)
            spread = np.sqrt(np.max(np.sum((Y - Yc[:, None]) ** 2, axis=2), axis=1))
            far = np.max(np.hypot(off[..., 0], off[..., 1]), axis=1)
            rad = (R + spread) * (1 + 1e-9) + b.slack * (b.reach + far)
            gap = np.maximum(np.maximum(b.lo - Yc, Yc - b.hi), 0.0)
            near = np.flatnonzero(np.einsum("ki,ki->k", gap, gap) <= rad * rad)
            if not len(near):
                continue
            hits = b.tree.query_ball_point(Yc[near], rad[near])
            lens = np.fromiter((len(h) for h in hits), dtype=np.int64, count=len(hits))
            out_q.append(np.repeat(near, lens))
            out_s.append(b.ids[np.fromiter(itertools.chain.from_iterable(hits), dtype=np.int64,
                                           count=int(lens.sum()))])
        return np.concatenate(out_q), np.concatenate(out_s)

    def closer_than(self, Q: np.ndarray, r2: np.ndarray, owners: np.ndarray) -> np.ndarray:
        """For each query, a site not in ``owners[query]`` with d^2 < r2 (1 - TIE)^2, else -1."""
        owners = np.asarray(owners, dtype=np.int64).reshape(len(Q), -1)
        qi, si, _ = self.candidates(Q, np.asarray(r2) * (1 - TIE) ** 2)
        foreign = ~np.any(si[:, None] == owners[qi], axis=1)
        out = np.full(len(Q), -1, dtype=np.int64)
        out[qi[foreign][::-1]] = si[foreign][::-1]
        return out
