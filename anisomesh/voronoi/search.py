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

import itertools
import math
from typing import List, Optional, Tuple

import numpy as np
from scipy.spatial import cKDTree

from .. import accel
from ..metric.tensors import eig_abc, spectral_abc
from .predicates import dist2
from .search_compiled import compiled_pairs

#: buckets of fewer than ``SMALL_BUCKET`` sites are bucketed again in cells this many times
#: wider, up to ``COARSE_LEVELS`` times, before their sites go to the Euclidean groups (a
#: 1,300:1 layer along curves: the groups' Euclidean balls, one tangential size wide, held a
#: hundred times the sites the exact test kept)
COARSEN, COARSE_LEVELS = 2.0, 2
#: width of the log-tensor cells that make a bucket (sizes within a factor of about 1.6).  0.7
#: made 2.5 times as many buckets at 100k sites and the whole run 4% slower; but wider cells
#: loosen the bound c_B, and an ungraded field with jumps (120k triangles from 113 seeds) spent
#: 107 s instead of 64 s in the global Voronoi-vertex check
LOG_STEP = 1.0
EPS = float(np.finfo(float).eps)
#: squared metric radius above which :meth:`SiteIndex.any_closer` tries the nearest sites first
WIDE_R2 = 4.0
#: how many Euclidean nearest sites that first test looks at
NEAREST = 8
#: :meth:`SiteIndex.pairs_within` searches queries whose radii are within this factor
#: together (at the largest of them)
RADIUS_CLASS = 2.0
#: buckets of fewer sites than this are searched together (see :class:`SiteIndex`): on the
#: shock example 80 % of the bucket visits of a query batch were of buckets of 1-15 sites,
#: each paying the per-bucket numpy and k-d tree overhead for a handful of pairs
SMALL_BUCKET = 16
#: the small buckets' sites are grouped by their smallest eigenvalue, in steps of this
#: factor (their Euclidean search radius uses the group's smallest one)
GROUP_STEP = 4.0
#: queries whose small-site search radius exceeds this multiple of the batch's median are
#: searched one by one (see :meth:`SiteIndex._small_pairs`)
WIDE_RADIUS = 4.0
#: the groups serve a query batch of at most this many queries per small bucket; a larger
#: batch visits the small buckets one by one (same pairs: a group's search costs about its
#: queries, a bucket visit a fixed overhead; shock_fine's 100k-query batches against 30 small
#: buckets took 0.2 s grouped, the shock example's 4k against 80 a third of it bucket by bucket)
QUERIES_PER_SMALL_BUCKET = 2000
#: :class:`Targets` tests the sites whose sizes differ by at most this factor, and those of
#: tensor classes of fewer than ``CLASS_TREE_SITES`` sites, by Euclidean balls (looser than
#: the metric by the stretch); the others in the coordinates of their class
ROUND_STRETCH = 2.0
CLASS_TREE_SITES = 64
#: the throw-away k-d tree of each query group of :meth:`SiteIndex.pairs_within`: large
#: leaves, sliding-midpoint splits, no node shrinking (it is built once and searched once;
#: on the tanh front bench case its 597 builds and searches took 0.10 s instead of 0.16 s,
#: with the same pairs: only the exact test decides)
QUERY_TREE = dict(leafsize=64, balanced_tree=False, compact_nodes=False)


def _labels(key: np.ndarray) -> np.ndarray:
    """Dense labels 0..k-1 of the distinct rows of the integer ``key``, in row order."""
    key = key - key.min(axis=0)
    span = [int(v) + 1 for v in key.max(axis=0)]
    if math.prod(span) >= 2 ** 62:
        return np.unique(key, axis=0, return_inverse=True)[1].reshape(-1)
    flat = key[:, 0]
    for k in range(1, key.shape[1]):
        flat = flat * span[k] + key[:, k]
    return np.unique(flat, return_inverse=True)[1].reshape(-1)


def _flatten(hits) -> Tuple[np.ndarray, np.ndarray]:
    """``(row, item)`` index arrays of a k-d tree ball query's lists (one list per row)."""
    count = np.fromiter(map(len, hits), dtype=np.int64, count=len(hits))
    items = np.fromiter(itertools.chain.from_iterable(hits), dtype=np.int64, count=int(count.sum()))
    return np.repeat(np.arange(len(hits)), count), items


def _ranges(start: np.ndarray, stop: np.ndarray) -> np.ndarray:
    """Concatenation of ``arange(start[k], stop[k])`` over k, vectorised."""
    length = np.maximum(stop - start, 0)
    total = int(length.sum())
    if not total:
        return np.zeros(0, dtype=np.int64)
    offsets = np.repeat(start - np.cumsum(length) + length, length)
    return offsets + np.arange(total)


class _QueryGrid:
    """Query points sorted into a uniform grid, so that the queries in a rectangle are found
    row by row as contiguous runs (about ``PER_CELL`` queries per cell)."""

    PER_CELL = 4

    def __init__(self, q: np.ndarray):
        self.origin = q.min(axis=0)
        ext = np.maximum(q.max(axis=0) - self.origin, 1e-9 * (1.0 + np.abs(self.origin).max()))
        cells = max(1.0, min(len(q) / self.PER_CELL, 4e6))
        self.side = float(max(np.sqrt(ext[0] * ext[1] / cells), ext.max() / 2048.0))
        self.nx, self.ny = (int(v) + 1 for v in ext // self.side)
        c = np.minimum(((q - self.origin) // self.side).astype(np.int64), [self.nx - 1, self.ny - 1])
        cid = c[:, 1] * self.nx + c[:, 0]
        self.order = np.argsort(cid, kind="stable")
        self.start = np.searchsorted(cid[self.order], np.arange(self.nx * self.ny + 1))

    def in_rect(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Indices of the queries in the cells meeting the rectangle [lo, hi] (a superset)."""
        # the cell range by Python numbers (2-element array operations cost more than they do)
        (x0, y0), (x1, y1) = ((lo - self.origin) // self.side).tolist(), ((hi - self.origin) // self.side).tolist()
        tx, ty = self.nx - 1, self.ny - 1
        if x1 < 0 or y1 < 0 or x0 > tx or y0 > ty:
            return np.zeros(0, dtype=np.int64)
        i0, i1 = int(min(max(x0, 0), tx)), int(min(max(x1, 0), tx))
        rows = np.arange(int(min(max(y0, 0), ty)), int(min(max(y1, 0), ty)) + 1) * self.nx
        return self.order[_ranges(self.start[rows + i0], self.start[rows + i1 + 1])]


def _median(v: np.ndarray) -> float:
    """``np.median`` of a 1-d float array without NaN, by the same partition and mean of the
    middle values (the same bits), without its generic machinery (40 us a call)."""
    k = len(v) // 2
    if len(v) % 2:
        return float(np.partition(v, k)[k])
    part = np.partition(v, [k - 1, k])
    return float((part[k - 1] + part[k]) / 2.0)


def _radius_classes(r2: np.ndarray) -> List[np.ndarray]:
    """The positions of ``r2`` (squared radii) grouped by factors of ``RADIUS_CLASS`` in
    radius, largest first; one group (all, in order) when they are that close already.

    A query ball of the largest radius for every query costs the area ratio in candidate
    pairs: the padded balls of the global encroachment search under a 300:1 metric spread
    over a factor of several hundred, so one wide query made every other query gather
    hundreds of sites that the exact test then dropped."""
    r2 = np.asarray(r2, dtype=float)
    top = float(r2.max()) if len(r2) else 0.0
    if not len(r2) or not top > 0.0 or float(r2.min()) * RADIUS_CLASS ** 2 >= top:
        return [np.arange(len(r2))]
    level = np.floor(0.5 * np.log2(top / np.maximum(r2, top * 1e-300)) / math.log2(RADIUS_CLASS)).astype(np.int64)
    return [np.flatnonzero(level == v) for v in np.unique(level)]


class _Mapped:
    """A bucket's sites mapped by ``F_B`` and their k-d tree, built at its first use: the
    compiled search (:mod:`.search_compiled`) needs no tree, and the trees were almost half of
    an index's construction (0.02 s of 0.045 on the tanh front's seeding)."""

    __slots__ = ("points", "extent", "_tree")

    def __init__(self, points: np.ndarray):
        self.points = points
        #: the largest coordinate of the tree's box, for the rounding pad of the search
        self.extent = float(np.abs(points).max()) if len(points) else 0.0
        self._tree: Optional[cKDTree] = None

    @property
    def tree(self) -> cKDTree:
        if self._tree is None:
            self._tree = cKDTree(self.points)
        return self._tree


def _buckets(P: np.ndarray, M: np.ndarray, log_m: np.ndarray, sel: np.ndarray, step: float, tile_factor: float
             ) -> list:
    """The buckets of the sites ``sel`` (:class:`SiteIndex`'s tuples): their log-tensors
    ``log_m`` (rows ``(la, lb, lc)``) quantised in cells of ``step``, each class cut into
    square tiles of ``tile_factor`` times its largest size."""
    if not len(sel):
        return []
    P, M, log_m = P[sel], M[sel], log_m[sel]
    la, lb, lc = log_m.T
    cls = _labels(np.floor(log_m / step).astype(np.int64))
    n_cls = int(cls.max()) + 1
    count = np.bincount(cls, minlength=n_cls).astype(float)
    ma, mb, mc = (np.bincount(cls, v, minlength=n_cls) / count for v in (la, lb, lc))
    # M_B = exp(mean log M) per class; F_B = M_B^(1/2) and its inverse
    fa, fb, fc = spectral_abc(ma, mb, mc, lambda w: np.exp(0.5 * w))
    ia, ib, ic = spectral_abc(ma, mb, mc, lambda w: np.exp(-0.5 * w))
    log_lmax, log_lmin, _ = eig_abc(ma, mb, mc)
    tile = tile_factor * np.exp(-0.5 * log_lmin)   # the tile times the class's largest size
    cell = np.floor(P / tile[cls][:, None]).astype(np.int64)
    label = _labels(np.column_stack([cls, cell]))
    # c_B per bucket: the smallest eigenvalue of F_B^-1 M_w F_B^-1 over its sites
    f0, f1, f2 = ia[cls], ib[cls], ic[cls]
    a, b, c = M[:, 0, 0], 0.5 * (M[:, 0, 1] + M[:, 1, 0]), M[:, 1, 1]
    r0, r1 = f0 * a + f1 * b, f0 * b + f1 * c
    r2, r3 = f1 * a + f2 * b, f1 * b + f2 * c
    lam_hi, lam = eig_abc(r0 * f0 + r1 * f1, r0 * f1 + r1 * f2, r2 * f1 + r3 * f2)[:2]
    lam_max = eig_abc(a, b, c)[0]
    order = np.argsort(label, kind="stable")
    first = np.flatnonzero(np.r_[True, np.diff(label[order]) != 0])
    lo = np.minimum.reduceat(P[order], first, axis=0)
    hi = np.maximum.reduceat(P[order], first, axis=0)
    k = cls[order[first]]
    # rounding: c_B carries a relative error of about eps * cond(M_B); shrink it by a
    # generous multiple so that the bound stays a bound for very anisotropic classes
    cond = np.exp(log_lmax - log_lmin)[k]
    cb = np.minimum.reduceat(lam[order], first) * np.maximum(0.5, 1.0 - 64.0 * EPS * cond)
    root_lmax = np.sqrt(np.maximum.reduceat(lam_max[order], first)) * (1 + 1e-12)
    # and the largest eigenvalue of F_B^-1 M_w F_B^-1, for |F_w v| <= root_hi |F_B v| (the
    # directional padding of pairs_within), grown by the same rounding allowance
    root_hi = np.sqrt(np.maximum.reduceat(lam_hi[order], first) * (1.0 + 64.0 * EPS * cond)) * (1 + 1e-12)
    # sites mapped by F_B relative to their bucket's corner (small coordinates: rounding
    # of the k-d distances stays relative to the bucket's size, not to |P|)
    g0, g1, g2 = fa[cls], fb[cls], fc[cls]
    X = P - lo[label]
    Q = np.column_stack([g0 * X[:, 0] + g1 * X[:, 1], g1 * X[:, 0] + g2 * X[:, 1]])
    # Euclidean reach per unit metric radius: |x| <= |F_B^-1| |F_B x| <= |F_B x| / sqrt(lmin)
    stretch = np.exp(-0.5 * log_lmin[k]) / np.sqrt(cb) * (1 + 1e-12)
    FB = np.stack([np.stack([fa, fb], -1), np.stack([fb, fc], -1)], -2)
    return [(sel[ids], FB[k[j]], float(cb[j]), _Mapped(Q[ids]), lo[j], hi[j], float(stretch[j]), float(root_lmax[j]),
             float(root_hi[j]))
            for j, ids in enumerate(np.split(order, first[1:]))]


class SiteIndex:
    """k-d trees over sites bucketed by similar metric tensors and by place.

    A tensor class is split into square tiles of ``TILE`` times its largest size, so that
    every bucket is compact and a query batch visits each bucket's neighbourhood only.
    Buckets of fewer than :data:`SMALL_BUCKET` sites (a varying field makes many: the shock
    example's 4k seeds fell into 100 buckets, 80 of them under 16 sites) are not searched one
    by one: their sites go into a few groups of similar smallest eigenvalue, each searched
    with Euclidean balls (``|q - w| <= d_w(q) / sqrt(lmin(M_w))``) and the same exact test, so
    that a query batch returns the same pairs; batches of more than
    :data:`QUERIES_PER_SMALL_BUCKET` queries per small bucket visit them one by one instead.
    """

    TILE = 32.0

    def __init__(self, P: np.ndarray, M: np.ndarray):
        self.P, self.M = P, M
        self._tree: Optional[cKDTree] = None    # Euclidean k-d tree of all sites, on demand
        #: (site ids, F_B, c_B, F_B-mapped sites and their k-d tree, box lo, box hi, reach per unit,
        #: sqrt of the largest eigenvalue of the bucket's tensors, sqrt of the largest of
        #: ``F_B^-1 M_w F_B^-1``)
        self.buckets: List[Tuple[np.ndarray, np.ndarray, float, _Mapped, np.ndarray, np.ndarray, float,
                                 float, float]] = []
        #: the sites of the small buckets in groups of similar smallest eigenvalue: (site ids,
        #: Euclidean k-d tree of them, Euclidean reach per unit metric radius, the sites'
        #: bucket bounds sqrt(lmax) for ``pad``, their largest)
        self.groups: List[Tuple[np.ndarray, cKDTree, float, np.ndarray, float]] = []
        #: the small buckets themselves, searched one by one for large query batches
        self.small_buckets: list = []
        #: the buckets as the compiled search takes them (:meth:`_compiled_pairs`), on demand
        self._flat: Optional[tuple] = None
        self._extent = float(np.abs(P).max()) if len(P) else 0.0
        #: the sites' coordinates and tensor components (``M01 + M10`` as :func:`dist2` sums
        #: it), contiguous, for the exact test of :meth:`_dist2`
        self._x, self._y = np.ascontiguousarray(P[:, 0]), np.ascontiguousarray(P[:, 1])
        self._a, self._c = np.ascontiguousarray(M[:, 0, 0]), np.ascontiguousarray(M[:, 1, 1])
        self._s = M[:, 0, 1] + M[:, 1, 0]
        if not len(P):
            return
        la, lb, lc = spectral_abc(M[:, 0, 0], 0.5 * (M[:, 0, 1] + M[:, 1, 0]), M[:, 1, 1], np.log)
        log_m = np.stack([la, lb, lc], axis=1)
        # small buckets' sites are bucketed again in cells COARSEN times wider (a boundary
        # layer that turns along a curve spreads its sites over many small classes), and only
        # what stays small goes to the Euclidean groups
        small, small_root, todo = [], [], np.arange(len(P))
        for level in range(COARSE_LEVELS + 1):
            last = level == COARSE_LEVELS
            for bucket in _buckets(P, M, log_m, todo, LOG_STEP * COARSEN ** level, self.TILE * COARSEN ** level):
                ids = bucket[0]
                if len(ids) >= SMALL_BUCKET:
                    self.buckets.append(bucket)
                elif last:
                    small.append(ids)
                    small_root.append(np.full(len(ids), bucket[7]))
                    self.small_buckets.append(bucket)
            if last:
                break
            big = np.zeros(len(P), dtype=bool)
            for bucket in self.buckets:
                big[bucket[0]] = True
            todo = todo[~big[todo]]
            if not len(todo):
                break
        a, b, c = M[:, 0, 0], 0.5 * (M[:, 0, 1] + M[:, 1, 0]), M[:, 1, 1]
        if small:
            ids, root = np.concatenate(small), np.concatenate(small_root)
            lam_min = eig_abc(a[ids], b[ids], c[ids])[1]
            step = np.floor(np.log(lam_min) / np.log(GROUP_STEP)).astype(np.int64)
            for g in np.unique(step):
                sel = step == g
                # |q - w| <= d_w(q) / sqrt(lmin(M_w)); the margin covers the rounding of both
                reach = float(1.0 / np.sqrt(lam_min[sel].min())) * (1 + 1e-9)
                self.groups.append((ids[sel], cKDTree(P[ids[sel]]), reach, root[sel], float(root[sel].max())))

    def pairs_within(self, q: np.ndarray, r2: np.ndarray, pad: Optional[np.ndarray] = None,
                     along: Optional[np.ndarray] = None) -> Tuple[np.ndarray, np.ndarray]:
        """All (query index, site id) with ``d_site(q)^2 < r2[query]`` (site's own metric).

        With ``pad`` (Euclidean, per query) the radius of a site w is ``sqrt(r2) +
        sqrt(lmax(M_w)) pad`` instead, bounded per bucket by its largest eigenvalue: then no
        site that is closer than ``sqrt(r2)`` to some point within ``pad`` of the query is
        missed (a few more pairs come back).  With ``along`` as well ((N, 2) per query) the
        points are ``q + s along + e``, ``|s| <= 1``, ``|e| <= pad``, and the radius grows by
        ``|F_w along| + sqrt(lmax(M_w)) pad``, bounded per bucket by ``root_hi |F_B along|``
        (the small buckets' sites take ``sqrt(lmax) (|along| + pad)``): a thin tensor grows
        along its long direction by its long size's rate, not its short one's (the cover of a
        boundary layer's wall edges, :func:`.global_checks.encroached_edges`).  Each bucket gathers the queries of its
        neighbourhood from a grid of the queries, so its cost follows its neighbourhood, not
        the whole query set.  The pairs come in no particular order: without ``pad``, once
        numba is loaded (``accel.loaded``), the compiled search of :mod:`.search_compiled`
        returns the same pairs in another order.
        """
        out_q, out_w = [], []
        r2 = np.maximum(np.asarray(r2, dtype=float), 0.0)
        if not np.isfinite(r2).all():
            raise ValueError("pairs_within: the squared radii must be finite")
        if not len(q) or not (self.buckets or self.groups):
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        if along is not None and pad is None:
            raise ValueError("pairs_within: along needs pad")
        if pad is None and accel.loaded():
            kernel = compiled_pairs()
            if kernel is not None:
                return self._compiled_pairs(kernel, q, r2)
        buckets = self.buckets
        if len(q) <= QUERIES_PER_SMALL_BUCKET * len(self.small_buckets):
            iso = pad if along is None else pad + np.hypot(along[:, 0], along[:, 1])
            self._small_pairs(q, r2, iso, out_q, out_w)
        else:
            buckets = self.buckets + self.small_buckets
        grid: Optional[_QueryGrid] = None
        r_max, all_r2 = float(np.sqrt(r2.max())), r2
        # the queries by coordinate, gathered once per filter step below (each step keeps
        # the coordinates and radii of the queries it keeps, instead of gathering them from
        # ``q`` again)
        qx, qy = np.ascontiguousarray(q[:, 0]), np.ascontiguousarray(q[:, 1])
        q_lo, q_hi = np.array([qx.min(), qy.min()]), np.array([qx.max(), qy.max()])
        if pad is not None:
            # the padded radii are computed per bucket for the queries in its box only; the
            # box takes an upper bound of their largest (|F_B v| <= |F_B|_Frobenius |v|)
            root_r2, pad_max = np.sqrt(all_r2), float(pad.max())
            root_max = float(root_r2.max())
            along_max = float(np.hypot(along[:, 0], along[:, 1]).max()) if along is not None else 0.0
        for ids, FB, c, mapped, lo, hi, stretch, root_lmax, root_hi in buckets:
            if pad is not None:
                r_max = root_max + root_lmax * pad_max + root_hi * float(np.sqrt((FB * FB).sum())) * along_max
            box_lo, box_hi = lo - r_max * stretch, hi + r_max * stretch
            if (box_lo <= q_lo).all() and (box_hi >= q_hi).all():
                # the bucket's reach holds every query (one bucket of a constant metric):
                # no grid to build (it was a fifth of the time of such a call)
                near, take = np.arange(len(q)), slice(None)
            else:
                grid = grid if grid is not None else _QueryGrid(q)
                near = take = grid.in_rect(box_lo, box_hi)
                if not len(near):
                    continue
            xn, yn = qx[take], qy[take]
            if pad is None:
                rn = r2[take]
            else:
                grow = root_lmax * pad[take]
                if along is not None:   # F_B is symmetric
                    an = along[take]
                    grow = grow + root_hi * np.hypot(FB[0, 0] * an[:, 0] + FB[0, 1] * an[:, 1],
                                                     FB[1, 0] * an[:, 0] + FB[1, 1] * an[:, 1])
                rn = (root_r2[take] + grow) ** 2
            reach = np.sqrt(rn) * stretch
            keep = (xn >= lo[0] - reach) & (xn <= hi[0] + reach) & (yn >= lo[1] - reach) & (yn <= hi[1] + reach)
            near, xn, yn, rn = near[keep], xn[keep], yn[keep], rn[keep]
            if len(near) > 64:
                keep = self._near_cells(ids, xn, yn, float(np.sqrt(rn.max()) * stretch))
                near, xn, yn, rn = near[keep], xn[keep], yn[keep], rn[keep]
            if not len(near):
                continue
            # all pairs within the largest radius of each radius class at once (C loop),
            # then the exact test; the radius is padded by the rounding of mapped coordinates
            # of the bucket's size
            for group in _radius_classes(rn):
                xs, ys, rs = xn[group], yn[group], rn[group]
                qm = np.column_stack([xs - lo[0], ys - lo[1]]) @ FB.T
                radius = float(np.sqrt(rs.max() / c))
                extent = max(float(np.abs(qm).max()), mapped.extent, radius)
                radius = radius * (1 + 1e-12) + 64.0 * EPS * extent
                pairs = cKDTree(qm, **QUERY_TREE).sparse_distance_matrix(mapped.tree, radius, output_type="ndarray")
                if not len(pairs):
                    continue
                i = pairs["i"]
                w = ids[pairs["j"]]
                close = self._dist2(xs[i], ys[i], w) < rs[i]
                out_q.append(near[group][i[close]])
                out_w.append(w[close])
        if not out_q:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        return np.concatenate(out_q), np.concatenate(out_w)

    def _compiled_pairs(self, kernel, q: np.ndarray, r2: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """:meth:`pairs_within` without padding by the compiled search (the same pairs, in
        another order; :mod:`.search_compiled`), over every bucket, big and small."""
        if self._flat is None:
            buckets = self.buckets + self.small_buckets
            F = np.array([b[1] for b in buckets]).reshape(-1, 2, 2)
            lo = np.array([b[4] for b in buckets]).reshape(-1, 2)
            hi = np.array([b[5] for b in buckets]).reshape(-1, 2)
            sizes = [len(b[0]) for b in buckets]
            self._flat = (np.concatenate([b[0] for b in buckets]).astype(np.int64),
                          np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
                          *(np.ascontiguousarray(v) for v in (F[:, 0, 0], F[:, 0, 1], F[:, 1, 1])),
                          np.array([b[2] for b in buckets], dtype=float),
                          *(np.ascontiguousarray(v) for v in (lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])),
                          np.array([b[6] for b in buckets], dtype=float))
        grid = _QueryGrid(q)
        return kernel(np.ascontiguousarray(q[:, 0], dtype=float), np.ascontiguousarray(q[:, 1], dtype=float),
                      np.ascontiguousarray(r2), float(grid.origin[0]), float(grid.origin[1]), grid.side,
                      grid.nx, grid.ny, grid.order.astype(np.int64), grid.start.astype(np.int64),
                      self._x, self._y, self._a, self._s, self._c, *self._flat)

    def _dist2(self, x: np.ndarray, y: np.ndarray, w: np.ndarray) -> np.ndarray:
        """:func:`dist2` from the points ``(x, y)`` to the sites ``w`` in their metrics, from
        the contiguous components (the same operations in the same order, so the same bits;
        gathering the (k, 2, 2) tensors of the pairs was a tenth of a search)."""
        dx, dy = x - self._x[w], y - self._y[w]
        return self._a[w] * dx * dx + self._s[w] * dx * dy + self._c[w] * dy * dy

    def _small_pairs(self, q: np.ndarray, r2: np.ndarray, pad: Optional[np.ndarray], out_q: list, out_w: list
                     ) -> None:
        """:meth:`pairs_within` over the sites of the small buckets, a group at a time, by
        Euclidean balls (radius from the group's smallest eigenvalue, and with ``pad`` its
        sites' largest bucket bound), then the same exact test with the same radius per site
        as the bucket search would use.

        The balls go around the queries into the group's sites when there are fewer queries,
        else around the sites into a k-d tree of the queries (100k queries against 163 small
        sites: 0.2 s the first way), with the largest radius of the queries up to
        ``WIDE_RADIUS`` times the median; the queries beyond it take the first way, so that
        one wide query does not widen every site's ball.
        """
        if not self.groups:
            return
        extent = float(np.abs(q).max()) + self._extent
        root_r2 = np.sqrt(r2)
        q_tree: Optional[cKDTree] = None
        for ids, tree, reach, root, root_max in self.groups:
            radius = root_r2 if pad is None else root_r2 + root_max * pad
            radius = radius * reach + 64.0 * EPS * extent
            around_q = np.arange(len(q))
            qi_parts, j_parts = [], []
            if len(q) > len(ids):
                wide = radius > WIDE_RADIUS * _median(radius)
                around_q = np.flatnonzero(wide)
                if not wide.all():
                    if q_tree is None:
                        q_tree = cKDTree(q)
                    hits = q_tree.query_ball_point(self.P[ids], float(radius[~wide].max()), return_sorted=False)
                    j, qi = _flatten(hits)
                    keep = ~wide[qi]
                    qi_parts.append(qi[keep])
                    j_parts.append(j[keep])
            if len(around_q):
                hits = tree.query_ball_point(q[around_q], radius[around_q], return_sorted=False)
                qi, j = _flatten(hits)
                qi_parts.append(around_q[qi])
                j_parts.append(j)
            qi, j = np.concatenate(qi_parts), np.concatenate(j_parts)
            if not len(qi):
                continue
            w = ids[j]
            bound = r2[qi] if pad is None else (root_r2[qi] + root[j] * pad[qi]) ** 2
            close = self._dist2(q[qi, 0], q[qi, 1], w) < bound
            out_q.append(qi[close])
            out_w.append(w[close])

    def _near_cells(self, ids: np.ndarray, x: np.ndarray, y: np.ndarray, reach: float) -> np.ndarray:
        """Mask of the queries within ``reach`` (Euclidean, up to a cell) of a site of ``ids``.

        A bucket's bounding box can span the domain (a bucket of a long thin shock band); an
        occupancy grid of cells of side ``reach``, dilated by one cell, keeps only the
        queries next to its sites.
        """
        if not reach > 0.0:   # no site is closer than a zero radius
            return np.zeros(len(x), dtype=bool)
        origin = self.P[ids].min(axis=0)
        cs = np.floor((self.P[ids] - origin) / reach).astype(np.int64)
        # the sites' cells two from the border: after the dilation the outer ring stays
        # empty, so a query beyond the grid, clipped onto that ring, reads False (one flat
        # lookup per query instead of a bounds mask and a masked 2-d gather)
        nx, ny = int(cs[:, 0].max()) + 5, int(cs[:, 1].max()) + 5
        if nx * ny > 16_000_000:
            return np.ones(len(x), dtype=bool)
        occ = np.zeros((nx, ny), dtype=bool)
        occ[cs[:, 0] + 2, cs[:, 1] + 2] = True
        grown = occ.copy()
        grown[1:] |= occ[:-1]
        grown[:-1] |= occ[1:]
        occ = grown.copy()
        occ[:, 1:] |= grown[:, :-1]
        occ[:, :-1] |= grown[:, 1:]
        cx = np.floor((x - origin[0]) / reach) + 2
        cy = np.floor((y - origin[1]) / reach) + 2
        np.fmax(cx, 0.0, out=cx)                       # NaN -> 0: a corner, empty
        np.fmax(cy, 0.0, out=cy)
        np.fmin(cx, nx - 1.0, out=cx)
        np.fmin(cy, ny - 1.0, out=cy)
        return occ.ravel()[cx.astype(np.int64) * ny + cy.astype(np.int64)]

    def any_closer(self, q: np.ndarray, r2: np.ndarray, owners: np.ndarray, rel: float = 1e-9) -> np.ndarray:
        """For each query point, is some site other than its ``owners`` closer than r2?

        ``q`` (k,2), ``r2`` (k,) squared metric radii, ``owners`` (k,m) site ids excluded.
        A site counts when ``d_w(q)^2 < r2 (1 - rel)``.

        Queries with a wide radius (above :data:`WIDE_R2`) are first tested against their
        :data:`NEAREST` Euclidean nearest sites: such a ball holds many sites (a wedge
        boundary meeting a bisector far out held a thousand), and one of the nearest
        usually settles the answer before the exhaustive search, which the rest still get.
        """
        hit = np.zeros(len(q), dtype=bool)
        if not len(q):
            return hit
        r2 = np.asarray(r2, dtype=float) * (1.0 - rel)
        todo = np.arange(len(q))
        wide = np.flatnonzero(r2 > WIDE_R2)
        if len(wide) and len(self.P) > 1:
            if self._tree is None:
                self._tree = cKDTree(self.P)
            k = min(NEAREST, len(self.P))
            w = self._tree.query(q[wide], k=k)[1].reshape(len(wide), k)
            rows = np.repeat(wide, k)
            w = w.ravel()
            close = dist2(q[rows], self.P[w], self.M[w]) < r2[rows]
            close &= ~(owners[rows] == w[:, None]).any(axis=1)
            hit[rows[close]] = True
            todo = np.flatnonzero(~hit)
        qi, w = self.pairs_within(q[todo], r2[todo])
        qi = todo[qi]
        mine = (owners[qi] == w[:, None]).any(axis=1)
        hit[qi[~mine]] = True
        return hit


class Targets:
    """Fixed points ``X`` with squared radii ``r2`` that new sites must not reach: a site at
    z (tensor Mz) reaches x when ``d_z(x)^2 < r2[x]``, in the site's own metric (the curve
    sites and the guard samples of the curve edges, for the moved seeds of :mod:`.optimise`;
    the one-off clearance test of :mod:`.seeding` keeps its SiteIndex of the candidates,
    which was faster there on the scale_10k bench case: 0.10 against 0.23 s, line profile).

    The points are fixed and the sites come in batches (each relocation of the seed
    optimisation), so the k-d trees are of the points and kept: one Euclidean tree for the
    sites stretched at most :data:`ROUND_STRETCH` and those of small tensor classes (a ball
    of radius ``sqrt(max r2 / lmin(Mz))``), one per tensor class of the others (the classes
    of :class:`SiteIndex`, the points mapped by the class's cell-centre tensor ``F``; the
    ball ``|F (x - z)|^2 < max r2 / c_z``, ``c_z`` the smallest eigenvalue of
    ``F^-1 Mz F^-1``), then the exact test, the one :meth:`SiteIndex.pairs_within` makes.
    Building and querying a SiteIndex of every batch instead was 45% of the seed optimisation
    on the shock example (line profile).
    """

    def __init__(self, X: np.ndarray, r2: np.ndarray):
        self.X, self.r2 = X, r2
        self.r2_max = float(r2.max()) if len(r2) else 0.0
        self._extent = float(np.abs(X).max()) if len(X) else 0.0
        #: tensor class key -> (F, F^-1, k-d tree of F-mapped points, their extent)
        self._trees: dict = {}
        self._round: Optional[cKDTree] = None

    def reached(self, Z: np.ndarray, MZ: np.ndarray) -> np.ndarray:
        """Mask of the sites ``Z`` (tensors ``MZ``) that reach some point."""
        out = np.zeros(len(Z), dtype=bool)
        if not len(Z) or not self.r2_max > 0.0:
            return out
        a, b, c = MZ[:, 0, 0], 0.5 * (MZ[:, 0, 1] + MZ[:, 1, 0]), MZ[:, 1, 1]
        lmax, lmin, _ = eig_abc(a, b, c)
        euclidean = lmax <= ROUND_STRETCH ** 2 * lmin
        key = np.floor(np.stack(spectral_abc(a, b, c, np.log), axis=1) / LOG_STEP).astype(np.int64)
        cls = _labels(key)
        count = np.bincount(cls[~euclidean], minlength=int(cls.max()) + 1)
        euclidean |= count[cls] < CLASS_TREE_SITES
        ids = np.flatnonzero(euclidean)
        if len(ids):
            if self._round is None:
                self._round = cKDTree(self.X)
            extent = float(np.abs(Z[ids]).max()) + self._extent
            radius = np.sqrt(self.r2_max / lmin[ids]) * (1 + 1e-9) + 64.0 * EPS * extent
            self._exact(ids, self._round.query_ball_point(Z[ids], radius, return_sorted=False), Z, MZ, out)
        for k in np.flatnonzero(count >= CLASS_TREE_SITES):
            sel = np.flatnonzero(cls == k)
            F, Finv, tree, extent = self._class_tree(tuple(key[sel[0]].tolist()))
            # c_z: the smallest eigenvalue of F^-1 Mz F^-1, shrunk for its rounding
            f0, f1, f2 = Finv[0, 0], Finv[0, 1], Finv[1, 1]
            sa, sb, sc = a[sel], b[sel], c[sel]
            r0, r1, q0, q1 = f0 * sa + f1 * sb, f0 * sb + f1 * sc, f1 * sa + f2 * sb, f1 * sb + f2 * sc
            hi_, cz, _ = eig_abc(r0 * f0 + r1 * f1, r0 * f1 + r1 * f2, q0 * f1 + q1 * f2)
            cz = cz * np.maximum(0.5, 1.0 - 64.0 * EPS * hi_ / cz)
            Q = Z[sel] @ F.T
            radius = np.sqrt(self.r2_max / cz) * (1 + 1e-9) + 64.0 * EPS * (float(np.abs(Q).max()) + extent)
            self._exact(sel, tree.query_ball_point(Q, radius, return_sorted=False), Z, MZ, out)
        return out

    def _class_tree(self, key: tuple) -> Tuple[np.ndarray, np.ndarray, cKDTree, float]:
        """``F``, ``F^-1``, the k-d tree of the points mapped by ``F`` and their extent, for
        the tensor class ``key`` (its cell-centre tensor, so the same for every batch)."""
        if key not in self._trees:
            la, lb, lc = ((np.asarray(key, dtype=float) + 0.5) * LOG_STEP)[:, None]
            F = np.array(spectral_abc(la, lb, lc, lambda w: np.exp(0.5 * w)))[:, 0]
            Fi = np.array(spectral_abc(la, lb, lc, lambda w: np.exp(-0.5 * w)))[:, 0]
            F, Fi = np.array([[F[0], F[1]], [F[1], F[2]]]), np.array([[Fi[0], Fi[1]], [Fi[1], Fi[2]]])
            Q = self.X @ F.T
            self._trees[key] = (F, Fi, cKDTree(Q), float(np.abs(Q).max()))
        return self._trees[key]

    def _exact(self, ids: np.ndarray, hits, Z: np.ndarray, MZ: np.ndarray, out: np.ndarray) -> None:
        """Set ``out`` for the sites ``ids`` whose candidate points ``hits`` (a ball query's
        lists) include one they reach."""
        zi, x = _flatten(hits)
        zi = ids[zi]
        out[zi[dist2(self.X[x], Z[zi], MZ[zi]) < self.r2[x]]] = True
