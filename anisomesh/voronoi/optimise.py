"""Metric-unit optimisation of the seeded sites, before curve recovery and refinement.

The packing of :mod:`.seeding` leaves a random-looking set: Delaunay edges between
0.8 and 1.6 metric units, with the long ones where the error of an interpolant lives.  Each
cycle here works on the triangulation of all sites (seeds, curve sites, frame), flipped
toward the anisotropic dual (:mod:`.flips`):

1. *relocation*: every free seed moves to its anisotropic ODT point, the area-weighted mean
   of the circumcentres of its triangles, each triangle measured in its own metric.  Optimal
   Delaunay triangulations minimise the interpolation error of a quadratic whose Hessian is
   the metric (Chen & Xu 2004), which is what an interpolation metric asks for; a Laplacian
   (centroid) move, by contrast, drifts seeds toward the coarse side of a graded field;
2. *split*: an edge longer than :data:`SPLIT_LENGTH` gets a seed at its midpoint (at most one
   split per triangle per cycle);
3. *collapse*: a seed on an edge shorter than :data:`COLLAPSE_LENGTH` is removed and its star
   re-fanned from the edge's other end (stars of removed seeds disjoint, no triangle
   inverted, no edge doubled).

After the cycles, a few *settling* cycles only relocate (and flip): splits and collapses in
the last cycles left fresh seeds that had one relocation, and those spots were the worst
shaped triangles of the result.  One triangulation serves all settling cycles, since their
topology changes by flips only.

Curve sites and the frame never move.  Seeds stay :data:`CLEARANCE` metric units from curve
sites, inside the region they started in, and encroach no curve edge (no seed is closer, in
its own metric, to a sample of a curve edge than the edge's nearer end).  The last
relocation leaves the seeds next to fixed sites in place: moved there, they left violators
whose points encroach curve edges where a front meets the boundary obliquely, and the splits
cascaded (the bench's tanh front at 1500 triangles: curve edges down to 0.11 metric units,
0.49 with the pin).  Nothing here is trusted: the refinement that follows re-establishes
the Voronoi properties and the angle guarantee; the better the seeds, the less it inserts.

Measured on the bench's accuracy study (``python3 -m bench accuracy``: three functions at
3000, 6000 and 12000 expected triangles, against the better of BAMG and MMG2D on each): L2
error per node from 1.09-1.24x (at 6000, two Laplacian rounds instead) to 0.97-1.03x with 8
cycles, to 0.94-1.00x with 7 cycles and 3 settling cycles, and with triangle metrics in the
ODT points (geometric means over the counts, BAMG's figures medians of 3 runs) L2 0.96-0.99x
and H1 0.99x per function, where star metrics gave H1 0.985-1.003x; refinement insertions
down by 90-99% on the fronts and layers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Dict, Optional, Tuple

import numpy as np

from ..metric.tensors import deformation, sqrt_abc
from .flips import flip_rounds
from .search import SiteIndex, Targets
from .seeding import region_of
from .triangulation import DualTriangulation, half_edge_twins, orient_rows

#: edges longer than this (metric units, averaged tensor of the two ends) are split
SPLIT_LENGTH = math.sqrt(2.0)
#: seeds on edges shorter than this are removed
COLLAPSE_LENGTH = 1.0 / math.sqrt(2.0)
#: seeds stay this far from curve sites (metric units, in either metric); refinement splits
#: the curve edges that closer seeds would encroach
CLEARANCE = 0.5
#: a relocation moves a seed at most this far (metric units of the seed)
MAX_STEP = 0.5
#: cycles stop early once splits and collapses touch fewer than this share of the seeds
SETTLED = 0.005

#: kinds of sites
SEED, FIXED, FRAME = 0, 1, 2


@dataclass
class Sites:
    """Sites with their tensors, kinds (SEED, FIXED: curve and PRCG sites, FRAME) and regions, and the triangles."""

    P: np.ndarray
    M: np.ndarray
    kind: np.ndarray
    region: np.ndarray
    T: np.ndarray


def _edges(T: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interior edges of the triangulation ``T``: ends ``(x, y)`` as directed in triangle
    ``t1``, and ``(t1, t2)`` with ``t2`` the triangle on the other side."""
    m = len(T)
    x = T.T.ravel()                         # edge k of triangle t: T[t, k] -> T[t, k+1]
    y = T[:, [1, 2, 0]].T.ravel()
    owner = np.tile(np.arange(m), 3)
    k1, k2 = half_edge_twins(x, y, int(T.max()) + 1)
    return x[k1], y[k1], np.stack([owner[k1], owner[k2]], axis=1)


def _lengths(s: Sites, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Metric lengths of the segments (a, b) in the averaged tensor of their ends."""
    d = s.P[b] - s.P[a]
    Mm = 0.5 * (s.M[a] + s.M[b])
    return np.sqrt(np.maximum(Mm[:, 0, 0] * d[:, 0] ** 2 + 2 * Mm[:, 0, 1] * d[:, 0] * d[:, 1]
                              + Mm[:, 1, 1] * d[:, 1] ** 2, 0.0))


def odt_points(P: np.ndarray, M: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Anisotropic ODT point of every site: the mean of the circumcentres of its triangles
    weighted by their areas, each triangle measured in its own metric, the mean of its three
    vertex tensors (NaN for unused sites).

    That is the ODT update for a varying metric (Chen & Xu's energy summed triangle by
    triangle, each in its own metric).  Measuring the whole star in the site's metric instead
    (tried first) over-weights the triangles on the coarse side of a graded field, whose
    areas look large in a fine site's metric: seeds drifted out of the fine layers of a front
    into the coarser band between them, where refinement then packed in more sites (tanh
    front at 6000: the finest bands 8-12% under the metric's count, the band between them 10%
    over, 191 refinement insertions; with triangle metrics 135).

    The weighted circumcentre ``area * centre`` is finite even for flat triangles, so no
    triangle needs to be excluded.
    """
    n = len(P)
    # the triangle's metric and its symmetric root F, by components (no (m, 2, 2)
    # temporaries); the triangle is mapped by F, corner 0 at the origin
    f00, f01, f11 = sqrt_abc(*((M[T[:, 0], i, j] + M[T[:, 1], i, j] + M[T[:, 2], i, j]) / 3.0
                               for i, j in ((0, 0), (0, 1), (1, 1))))
    X0, Y0 = P[T[:, 0], 0], P[T[:, 0], 1]
    dx, dy = P[T[:, 1], 0] - X0, P[T[:, 1], 1] - Y0
    ux, uy = f00 * dx + f01 * dy, f01 * dx + f11 * dy
    dx, dy = P[T[:, 2], 0] - X0, P[T[:, 2], 1] - Y0
    wx, wy = f00 * dx + f01 * dy, f01 * dx + f11 * dy
    # the circumcentre of (0, u, w) is ((w_y |u|^2 - u_y |w|^2), (u_x |w|^2 - w_x |u|^2)) / D
    D = 2.0 * (ux * wy - uy * wx)                                       # 4 x signed area
    u2, w2 = ux * ux + uy * uy, wx * wx + wy * wy
    sgn = np.where(D >= 0, 0.25, -0.25)
    cx = sgn * (wy * u2 - uy * w2)                                      # area * centre
    cy = sgn * (ux * w2 - wx * u2)
    det = f00 * f11 - f01 * f01
    px = (f11 * cx - f01 * cy) / det                                    # back to the plane
    py = (f00 * cy - f01 * cx) / det
    area = 0.25 * np.abs(D)
    acc = np.zeros((n, 2))
    wsum = np.zeros(n)
    for k in range(3):
        v = T[:, k]
        # area * (centre - site), the centre taken from corner 0
        acc[:, 0] += np.bincount(v, px + (X0 - P[v, 0]) * area, minlength=n)
        acc[:, 1] += np.bincount(v, py + (Y0 - P[v, 1]) * area, minlength=n)
        wsum += np.bincount(v, area, minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        return P + acc / wsum[:, None]


class SeedOptimiser:
    """Relocation, splits and collapses of the seeds (see the module docstring).

    ``metric`` maps (n, 2) points to (n, 2, 2) tensors; ``flip_budget`` bounds the flip rounds
    after each step.
    """

    def __init__(self, domain, metric: Callable[[np.ndarray], np.ndarray], flip_budget: int = 30,
                 guarded: Optional[Tuple[np.ndarray, np.ndarray]] = None):
        self.domain = domain
        self.metric = metric
        self.flip_budget = flip_budget
        #: points on the curve edges with the squared metric distance to their nearer edge end:
        #: a seed closer (in its own metric) to such a point would encroach that curve edge
        self.guarded = guarded if guarded is not None else (np.zeros((0, 2)), np.zeros(0))
        self._fixed_index: Optional[SiteIndex] = None
        self._targets: Optional[Targets] = None
        self.stats: Dict[str, int] = {"relocated": 0, "split": 0, "collapsed": 0, "flips": 0, "cycles": 0,
                                      "settle_cycles": 0}

    # ----------------------------------------------------------------- driver
    def run(self, s: Sites, cycles: int, settle: int = 0) -> Sites:
        """Up to ``cycles`` optimisation cycles, then ``settle`` relocation-only ones; returns
        the sites ordered curve sites, seeds, frame (curve sites keep their indices) with
        their flipped triangulation."""
        tri = self._flipped(s)
        seeds = max(1, int(np.count_nonzero(s.kind == SEED)))
        for cycle in range(cycles):
            self.stats["cycles"] += 1
            changed = self._split_and_collapse(s)
            settled = changed < SETTLED * seeds
            self._relocate(s, pin_boundary=settle == 0 and (settled or cycle == cycles - 1))
            tri = self._flipped(s)
            if settled:
                break
        # settling: the topology changes by flips only, so the last triangulation serves
        # every relocation and its flips
        for k in range(settle):
            self.stats["settle_cycles"] += 1
            self._relocate(s, pin_boundary=k == settle - 1)
            n = len(s.P)
            tri.P[:n], tri.M[:n] = s.P, s.M
            self.stats["flips"] += flip_rounds(tri, tri.live_ids(), self.flip_budget)
            s.T = tri.T[tri.live_ids()]
        return _ordered(s)

    def _flipped(self, s: Sites) -> DualTriangulation:
        """The triangulation of ``s`` flipped toward the dual; ``s.T`` becomes its triangles."""
        tri = DualTriangulation(s.P, s.M, s.T)
        self.stats["flips"] += flip_rounds(tri, tri.live_ids(), self.flip_budget)
        s.T = tri.T[tri.live_ids()]
        return tri

    # ----------------------------------------------------------------- steps
    def _free_seeds(self, s: Sites) -> np.ndarray:
        """Seeds that may move or go: in some triangle, none of them with a frame site."""
        n = len(s.P)
        used = np.zeros(n, dtype=bool)
        used[s.T.ravel()] = True
        near_frame = np.zeros(n, dtype=bool)
        has_frame = (s.kind[s.T] == FRAME).any(axis=1)
        near_frame[s.T[has_frame].ravel()] = True
        return (s.kind == SEED) & used & ~near_frame

    @staticmethod
    def _near_fixed(s: Sites) -> np.ndarray:
        """Sites within two rings of a fixed site: the only seeds whose moves and splits can
        come near a curve (a step is at most MAX_STEP, rings are about a unit apart)."""
        near = s.kind == FIXED
        for _ in range(2):
            touch = near[s.T].any(axis=1)
            near = near.copy()
            near[s.T[touch].ravel()] = True
        return near

    def _acceptable(self, s: Sites, Z: np.ndarray, MZ: np.ndarray, home: np.ndarray,
                    near: np.ndarray) -> np.ndarray:
        """Which new positions Z (tensors MZ) lie in region ``home`` and clear of curve sites;
        only the positions flagged ``near`` (a curve) are tested."""
        ok = np.ones(len(Z), dtype=bool)
        test = np.flatnonzero(near)
        if not len(test):
            return ok
        good = region_of(self.domain, Z[test]) == home[test]
        fixed = np.flatnonzero(s.kind == FIXED)      # fixed sites never move: index them once
        if self._fixed_index is None and len(fixed):
            self._fixed_index = SiteIndex(s.P[fixed], s.M[fixed])
        ids = test[good]
        if len(ids) and len(fixed):
            # clear of the fixed sites in either metric, and off every curve edge's guard
            r2 = CLEARANCE * CLEARANCE
            near, _ = self._fixed_index.pairs_within(Z[ids], np.full(len(ids), r2))
            if self._targets is None:
                z, own2 = self.guarded
                self._targets = Targets(np.vstack([s.P[fixed], z]),
                                         np.concatenate([np.full(len(fixed), r2), own2]))
            keep = ~self._targets.reached(Z[ids], MZ[ids])
            keep[near] = False
            good[good] = keep
        ok[test] = good
        return ok

    def _relocate(self, s: Sites, pin_boundary: bool = False) -> None:
        """Move the free seeds to their ODT points (steps capped, inversions undone); with
        ``pin_boundary`` the seeds next to a fixed site stay."""
        free = self._free_seeds(s)
        if pin_boundary:
            touch = (s.kind[s.T] == FIXED).any(axis=1)
            free[s.T[touch].ravel()] = False
        free = np.flatnonzero(free)
        target = odt_points(s.P, s.M, s.T)[free]
        step = target - s.P[free]
        F = deformation(s.M[free])
        mstep = np.hypot(F[:, 0, 0] * step[:, 0] + F[:, 0, 1] * step[:, 1],
                         F[:, 1, 0] * step[:, 0] + F[:, 1, 1] * step[:, 1])
        good = np.isfinite(mstep)
        scale = np.where(good, np.minimum(1.0, MAX_STEP / np.maximum(mstep, 1e-300)), 0.0)
        step = np.where(good[:, None], step, 0.0) * scale[:, None]
        moving = mstep * scale > 1e-9
        free, step = free[moving], step[moving]
        Z = s.P[free] + step
        MZ = np.asarray(self.metric(Z), dtype=float).reshape(-1, 2, 2)
        ok = self._acceptable(s, Z, MZ, s.region[free], self._near_fixed(s)[free])
        free, Z, MZ = free[ok], Z[ok], MZ[ok]
        P0, M0 = s.P.copy(), s.M.copy()
        s.P[free], s.M[free] = Z, MZ
        moved = np.zeros(len(s.P), dtype=bool)
        moved[free] = True
        T = s.T
        while True:   # each round puts back at least one moved seed, or stops
            flat = orient_rows(s.P[T[:, 0]], s.P[T[:, 1]], s.P[T[:, 2]]) <= 0
            back = np.unique(T[flat])
            back = back[moved[back]]
            if not len(back):
                break
            s.P[back], s.M[back] = P0[back], M0[back]
            moved[back] = False
        self.stats["relocated"] += int(moved.sum())

    def _split_and_collapse(self, s: Sites) -> int:
        """Splits of long edges, then collapses of short ones whose stars no split touched,
        from one list of the edges; returns how many sites were added or removed."""
        x, y, tt = _edges(s.T)
        length = _lengths(s, x, y)
        touched = np.zeros(len(s.T), dtype=bool)
        done = self._split(s, x, y, tt, length, touched)
        touched = np.concatenate([touched, np.ones(len(s.T) - len(touched), dtype=bool)])
        return done + self._collapse(s, x, y, length, touched)

    def _split(self, s: Sites, x: np.ndarray, y: np.ndarray, tt: np.ndarray, length: np.ndarray,
               touched: np.ndarray) -> int:
        """Seeds at the midpoints of the long edges among (x, y) (triangles tt, lengths
        ``length``), at most one per triangle; flags the rows it rewrites in ``touched`` and
        appends two rows per split; returns how many."""
        kx, ky = s.kind[x], s.kind[y]
        cand = (kx != FRAME) & (ky != FRAME) & ((kx == SEED) | (ky == SEED))
        x, y, tt, length = x[cand], y[cand], tt[cand], length[cand]
        long_ = length > SPLIT_LENGTH
        x, y, tt, length = x[long_], y[long_], tt[long_], length[long_]
        if not len(x):
            return 0
        order = np.argsort(-length, kind="stable")
        x, y, tt = x[order], y[order], tt[order]
        rank = np.arange(len(x))
        first = np.full(len(s.T), len(x), dtype=np.int64)
        np.minimum.at(first, tt.ravel(), np.repeat(rank, 2))
        go = (first[tt[:, 0]] == rank) & (first[tt[:, 1]] == rank)
        x, y, tt = x[go], y[go], tt[go]
        Z = 0.5 * (s.P[x] + s.P[y])
        MZ = np.asarray(self.metric(Z), dtype=float).reshape(-1, 2, 2)
        home = np.where(s.kind[x] == SEED, s.region[x], s.region[y])
        near = self._near_fixed(s)
        ok = self._acceptable(s, Z, MZ, home, near[x] | near[y])
        # both ends seeds of one region, or the midpoint would sit across a curve
        ok &= (s.kind[x] != SEED) | (s.kind[y] != SEED) | (s.region[x] == s.region[y])
        x, y, tt, Z, MZ, home = x[ok], y[ok], tt[ok], Z[ok], MZ[ok], home[ok]
        k = len(x)
        if not k:
            return 0
        n = len(s.P)
        mid = np.arange(n, n + k)
        T = s.T
        t1, t2 = tt[:, 0], tt[:, 1]
        c = T[t1].sum(axis=1) - x - y          # opposite vertices
        d = T[t2].sum(axis=1) - x - y
        T[t1] = np.column_stack([x, mid, c])
        T[t2] = np.column_stack([y, mid, d])
        touched[t1] = touched[t2] = True
        s.T = np.vstack([T, np.column_stack([mid, y, c]), np.column_stack([mid, x, d])])
        s.P = np.vstack([s.P, Z])
        s.M = np.vstack([s.M, MZ])
        s.kind = np.concatenate([s.kind, np.full(k, SEED, dtype=s.kind.dtype)])
        s.region = np.concatenate([s.region, home])
        self.stats["split"] += k
        return k

    def _collapse(self, s: Sites, x: np.ndarray, y: np.ndarray, length: np.ndarray,
                  touched: np.ndarray) -> int:
        """Remove free seeds on the short edges among (x, y) (disjoint stars free of
        ``touched`` rows, valid re-fans); returns how many."""
        free = self._free_seeds(s)
        n = len(s.P)
        # mean length of the interior edges at each site: of two free ends, the one in the
        # more crowded star goes (the edge's direction, which decided before, is an accident
        # of the triangle order)
        with np.errstate(invalid="ignore", divide="ignore"):
            crowd = ((np.bincount(x, length, minlength=n) + np.bincount(y, length, minlength=n))
                     / (np.bincount(x, minlength=n) + np.bincount(y, minlength=n)))
        cand = free[x] | free[y]
        x, y, length = x[cand], y[cand], length[cand]
        short = length < COLLAPSE_LENGTH
        x, y, length = x[short], y[short], length[short]
        if not len(x):
            return 0
        x_goes = ~free[y] | (free[x] & ((crowd[x] < crowd[y]) | ((crowd[x] == crowd[y]) & (x < y))))
        v = np.where(x_goes, x, y)             # the seed that goes
        w = np.where(x_goes, y, x)             # the end its star is re-fanned from
        order = np.argsort(length, kind="stable")
        v, w = v[order], w[order]
        _, once = np.unique(v, return_index=True)   # the shortest edge of each seed
        once = np.sort(once)
        v, w = v[once], w[once]
        T = s.T
        while len(v):
            rank = np.full(n, len(v), dtype=np.int64)
            rank[v] = np.arange(len(v))
            tri_min = np.where(touched, -1, rank[T].min(axis=1))
            # a seed goes when every triangle of its star is claimed by it
            lost = np.zeros(n, dtype=bool)
            for k in range(3):
                u = T[:, k]
                lost[u[(rank[u] < len(v)) & (tri_min != rank[u])]] = True
            keep = ~lost[v]
            v, w = v[keep], w[keep]
            target = np.arange(n)
            target[v] = w
            NT = target[T]
            gone = (NT[:, 0] == NT[:, 1]) | (NT[:, 1] == NT[:, 2]) | (NT[:, 2] == NT[:, 0])
            changed = np.flatnonzero((NT != T).any(axis=1) & ~gone)
            C = NT[changed]
            bad_rows = np.zeros(len(T), dtype=bool)
            bad_rows[changed] = (orient_rows(s.P[C[:, 0]], s.P[C[:, 1]], s.P[C[:, 2]])
                                 <= 1e-12 * _scale2(s.P, C))
            # a doubled edge is new, so it ends at a re-fan centre: only rows holding one
            is_w = np.zeros(n, dtype=bool)
            is_w[w] = True
            around = np.flatnonzero(is_w[NT].any(axis=1) & ~gone)
            if len(around):
                bad_rows |= _doubled_edges(NT[around], around, len(T)) & (NT != T).any(axis=1)
            if not bad_rows.any():
                break
            culprit = np.zeros(n, dtype=bool)
            culprit[T[bad_rows].ravel()] = True    # each bad row holds a seed that goes
            v, w = v[~culprit[v]], w[~culprit[v]]
        if not len(v):
            return 0
        s.T = NT[~gone]
        alive = np.ones(n, dtype=bool)
        alive[v] = False
        _compact(s, alive)
        self.stats["collapsed"] += len(v)
        return len(v)


def _scale2(P: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Squared longest side of each triangle (the scale of its orientation test)."""
    a, b, c = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]
    return np.maximum.reduce([((b - a) ** 2).sum(axis=1), ((c - b) ** 2).sum(axis=1), ((a - c) ** 2).sum(axis=1)])


def _doubled_edges(T: np.ndarray, rows: np.ndarray, m: int) -> np.ndarray:
    """Mask over ``m`` rows: the rows ``rows`` (triangles ``T``) holding a directed edge that
    another triangle also holds (a fold)."""
    x = T.T.ravel()
    y = T[:, [1, 2, 0]].T.ravel()
    owner = np.tile(rows, 3)
    n = int(max(x.max(), y.max())) + 1
    key = x * n + y
    _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    out = np.zeros(m, dtype=bool)
    out[owner[cnt[inv.reshape(-1)] > 1]] = True
    return out


def _compact(s: Sites, alive: np.ndarray) -> None:
    """Drop the sites not ``alive`` and renumber the triangles."""
    new_id = np.cumsum(alive) - 1
    s.T = new_id[s.T]
    s.P, s.M, s.kind, s.region = s.P[alive], s.M[alive], s.kind[alive], s.region[alive]


def _ordered(s: Sites) -> Sites:
    """The sites reordered curve sites, seeds, frame (stable within each kind)."""
    perm = np.concatenate([np.flatnonzero(s.kind == FIXED), np.flatnonzero(s.kind == SEED),
                           np.flatnonzero(s.kind == FRAME)])
    inv = np.empty(len(perm), dtype=np.int64)
    inv[perm] = np.arange(len(perm))
    return Sites(s.P[perm], s.M[perm], s.kind[perm], s.region[perm], inv[s.T])
