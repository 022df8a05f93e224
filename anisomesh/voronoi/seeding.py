"""Metric-aware packing of interior sites (docs/design.md section 3.3).

Starting refinement from the bare curve sites makes the anisotropic diagram wild: huge
triangles whose sites disagree about size and direction, many of them without any Voronoi
vertex.  Instead the interior is seeded in one pass with sites about one metric unit apart:

1. a quadtree over the domain's bounding box is refined until the metric is nearly constant on
   each leaf (log-Euclidean variation between a leaf's centre and its corners below a bound);
2. each leaf is filled with the points of an equilateral lattice of its centre metric
   (``F^-1 u`` for ``u`` on a triangular lattice of half a metric unit), those inside the leaf;
3. points outside the domain, or closer than ``clearance`` metric units to a curve site, are
   dropped, and of the rest a maximal subset no two closer than ``spacing_min`` (in either
   metric) is kept (vectorised independent-set rounds with fixed pseudo-random priorities).

Refinement then only mends the seams between leaves and the layer next to the curves.
"""
from __future__ import annotations

import math
import weakref
from typing import List, Optional, Tuple

import numpy as np

from ..geometry.arrangement import contains_points
from ..metric.nearest import CurveProjector
from ..metric.tensors import eig_abc, spectral_abc
from .predicates import dist2
from .search import SiteIndex

#: largest log-Euclidean distance between a leaf's centre and corner metrics
LEAF_VARIATION = 0.35
#: a leaf is split at least while it is larger than this many of its largest sizes
LEAF_SIZES = 6.0
MAX_LEVELS = 24
#: candidates come from a lattice twice finer than the target (metric units), so that the
#: greedy thinning fills narrow leaves and the seams between leaves (measured: shock at scale
#: 3 seeded 2618 sites instead of 2063 of the 3515 expected)
CANDIDATE_SPACING = 0.5
#: kept sites are at least this far apart (metric units, in either site's metric)
SPACING_MIN = 0.8
#: a leaf at least this many metric units wide (across its smallest size) is seeded with the
#: unit lattice directly
WIDE_LEAF = 6.0


def _log_abc(M: np.ndarray) -> np.ndarray:
    """Components ``(a, b, c)`` of the matrix logarithms of the SPD tensors ``M``, (n, 3), in
    closed form (a stacked ``eigh`` was 88% of the leaf search on the shock example)."""
    return np.stack(spectral_abc(M[:, 0, 0], 0.5 * (M[:, 0, 1] + M[:, 1, 0]), M[:, 1, 1], np.log), axis=1)


class _Once:
    """The metric at points, each distinct point (bit for bit) evaluated once: the corners a
    quadtree level shares between its cells, and the centres and corners of the level
    before it that are its cells' corners (about half of the leaf search's points on
    campaign seed 233, whose boundary layer costs about 10 us a point)."""

    def __init__(self, metric):
        self.metric = metric
        #: the points of the last call as sorted complex keys, and their tensors
        self._keys = np.zeros(0, dtype=complex)
        self._tensors = np.zeros((0, 2, 2))

    def __call__(self, pts: np.ndarray) -> np.ndarray:
        keys, inverse = np.unique(np.ascontiguousarray(pts, dtype=float).view(complex).ravel(), return_inverse=True)
        at = np.minimum(np.searchsorted(self._keys, keys), max(len(self._keys) - 1, 0))
        known = (self._keys[at] == keys) if len(self._keys) else np.zeros(len(keys), dtype=bool)
        tensors = np.empty((len(keys), 2, 2))
        tensors[known] = self._tensors[at[known]]
        new = keys[~known]
        if len(new):
            tensors[~known] = np.asarray(self.metric(np.column_stack([new.real, new.imag])), dtype=float)
        self._keys, self._tensors = keys, tensors
        return tensors[inverse.ravel()]


def _leaves(metric, bbox) -> List[np.ndarray]:
    """Quadtree leaves (cx, cy, half) on which the metric is nearly constant."""
    x0, y0, x1, y1 = bbox
    half = 0.5 * max(x1 - x0, y1 - y0) * (1 + 1e-9)
    cells = np.array([[0.5 * (x0 + x1), 0.5 * (y0 + y1), half]])
    leaves = []
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float)
    once = _Once(metric)
    for _ in range(MAX_LEVELS):
        if not len(cells):
            break
        c = cells[:, :2]
        h = cells[:, 2:3]
        pts = np.vstack([c] + [c + h * k for k in corners])
        M = once(pts)
        L = _log_abc(M).reshape(5, len(cells), 3)
        dL = L[1:] - L[0]
        var = np.sqrt(dL[..., 0] ** 2 + 2.0 * dL[..., 1] ** 2 + dL[..., 2] ** 2).max(axis=0)   # Frobenius
        lmin = eig_abc(M[: len(cells), 0, 0], 0.5 * (M[: len(cells), 0, 1] + M[: len(cells), 1, 0]),
                       M[: len(cells), 1, 1])[1]
        h_large = 1 / np.sqrt(lmin)
        # a varying leaf is split only while it holds a few unit cells: its size against the
        # geometric mean of the two sizes (the smallest size alone, for an isotropic metric),
        # not the smallest size, which would split a thin layer's leaves down to squares of
        # its thickness, far more leaves than sites
        det = (M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]).reshape(5, len(cells))
        h_mean = det.max(axis=0) ** -0.25
        split = ((var > LEAF_VARIATION) & (cells[:, 2] > 0.75 * h_mean)) | (cells[:, 2] > LEAF_SIZES * h_large)
        leaves.append(cells[~split])
        s = cells[split]
        hh = 0.5 * s[:, 2:3]
        cells = np.vstack([np.hstack([s[:, :2] + hh * k, hh]) for k in corners]) if len(s) else np.zeros((0, 3))
    if len(cells):
        leaves.append(cells)
    return leaves


def _lattices(leaves: np.ndarray, M: np.ndarray, spacing: np.ndarray) -> np.ndarray:
    """Points of the equilateral lattice of metric ``M[k]`` with edges of ``spacing[k]``
    metric units inside the square leaf k = (cx, cy, half), for all leaves at once (leaf by
    leaf, row by row of each lattice)."""
    # u = F x maps the metric to the Euclidean one; any rotation of u would do, and this one
    # puts the fine direction along u_x, so that the lattice rows run along the long side of
    # the leaf's image: rows then number about the points, not the leaf's extent in its
    # smallest size (a 1e-6 boundary layer on a unit square made 27 million nearly empty
    # rows with the symmetric root)
    w, U = np.linalg.eigh(M)
    w, U = w[:, ::-1], U[:, :, ::-1]                     # largest eigenvalue first
    root = np.sqrt(w)
    F = np.swapaxes(U, 1, 2) * (root / spacing[:, None])[:, :, None]
    Finv = U * (spacing[:, None] / root)[:, None, :]
    corners = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    box = leaves[:, None, :2] + leaves[:, None, 2:3] * corners          # (k, 4, 2)
    u = np.einsum("kij,kcj->kci", F, box)
    r3 = math.sqrt(3.0) / 2.0
    j0 = np.floor(u[:, :, 1].min(axis=1) / r3).astype(np.int64)
    j1 = np.ceil(u[:, :, 1].max(axis=1) / r3).astype(np.int64)
    nj = j1 - j0 + 1
    # row by row, the span of the leaf's image (a parallelogram) at height r3 J: the lattice
    # points of a row are I + J/2 for I between its two crossings (padded by one; the exact
    # test below decides), not the whole bounding box of a thin, slanted image
    row_leaf = np.repeat(np.arange(len(leaves)), nj)
    J_row = j0[row_leaf] + np.arange(int(nj.sum())) - np.repeat(np.cumsum(nj) - nj, nj)
    y = r3 * J_row
    ux, uy = u[row_leaf, :, 0], u[row_leaf, :, 1]                     # (rows, 4) corners
    vx, vy = np.roll(ux, -1, axis=1), np.roll(uy, -1, axis=1)          # the next corners
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (y[:, None] - uy) / (vy - uy)
    cross = (t >= 0.0) & (t <= 1.0)
    xc = ux + np.where(cross, t, 0.0) * (vx - ux)
    lo = np.where(cross, xc, np.inf).min(axis=1)
    hi = np.where(cross, xc, -np.inf).max(axis=1)
    has = lo <= hi
    i0 = np.where(has, np.floor(lo - 0.5 * J_row) - 1, 0).astype(np.int64)
    ni = np.where(has, np.ceil(hi - 0.5 * J_row) + 1 - i0 + 1, 0).astype(np.int64)
    if len(ni) and ni.max() > 4_000_000:
        raise MemoryError("seeding lattice too large for one leaf")
    row = np.repeat(np.arange(len(ni)), ni)
    leaf = row_leaf[row]
    J = J_row[row]
    Ii = i0[row] + np.arange(int(ni.sum())) - np.repeat(np.cumsum(ni) - ni, ni)     # I of the text
    a, b = Ii + 0.5 * J, r3 * J
    X = np.column_stack([Finv[leaf, 0, 0] * a + Finv[leaf, 0, 1] * b,
                         Finv[leaf, 1, 0] * a + Finv[leaf, 1, 1] * b])
    c, half = leaves[leaf, :2], leaves[leaf, 2]
    inside = (np.abs(X[:, 0] - c[:, 0]) < half) & (np.abs(X[:, 1] - c[:, 1]) < half)
    return X[inside]


#: points within this many chord errors of a curve are placed by the exact curve, not the polygon
CHORD_BAND = 2.0
#: the cells of :class:`_CurveBand`'s grid are about the domain's size over this
BAND_CELLS = 1024


class _CurveBand:
    """Where :func:`region_of` asks the exact curves: the points within ``band[k]`` of curve
    ``k`` (its chord errors times ``CHORD_BAND``), found through a grid of cells flagged about
    samples of the curves (a distance floor of every point, the first version, cost 2.7 us a
    point where a Bezier has sample levels: 60 ms per 20,000 points on the bench's
    ``curves``), then projected onto them.

    A cell is at least ``2 band.max()`` wide and the samples are at most half a cell apart
    along each curved curve (by a bound of its speed), so a point within ``band`` of a curve
    is within a cell of a sample: in its cell or a neighbour, all flagged."""

    def __init__(self, domain, band: np.ndarray):
        self.band = band
        curved = np.flatnonzero(band > 0.0)
        self.cell = max(domain.size / BAND_CELLS, 2.0 * float(band.max()))
        samples = []
        for k in curved:
            c = domain.curves[int(k)]
            t0, t1 = float(c.t0), float(c.t1)
            probe = np.linspace(t0, t1, 257)
            speed = float(np.hypot(*np.asarray(c.derivative(probe), dtype=float).reshape(-1, 2).T).max())
            n = int(np.clip(np.ceil(1.5 * speed * (t1 - t0) / (0.5 * self.cell)), 2, 1_000_000))
            samples.append(np.asarray(c.point(np.linspace(t0, t1, n + 1)), dtype=float).reshape(-1, 2))
        xy = np.vstack(samples)
        self.origin = xy.min(axis=0) - 2.0 * self.cell
        ij = np.floor((xy - self.origin) / self.cell).astype(np.int64)
        self.flags = np.zeros(tuple(ij.max(axis=0) + 3), dtype=bool)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                self.flags[ij[:, 0] + di, ij[:, 1] + dj] = True
        self.ends = np.array([[float(c.t0), float(c.t1)] for c in domain.curves])
        tips = [np.asarray(c.point(e), dtype=float).reshape(2, 2) for c, e in zip(domain.curves, self.ends)]
        self.closed = np.array([np.hypot(*(p[0] - p[1])) <= 1e-12 * domain.size for p in tips])
        self.projector = CurveProjector(domain.curves, spacing=float(band.max()))

    def near(self, xy: np.ndarray) -> np.ndarray:
        """Indices of the points that may lie within ``band`` of a curve."""
        ij = np.floor((xy - self.origin) / self.cell)
        ok = (ij >= 0).all(axis=1) & (ij[:, 0] < self.flags.shape[0]) & (ij[:, 1] < self.flags.shape[1])
        ok[ok] = self.flags[ij[ok, 0].astype(np.int64), ij[ok, 1].astype(np.int64)]
        return np.flatnonzero(ok)


#: per domain, its :class:`_CurveBand`
_BANDS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def region_of(domain, xy: np.ndarray) -> np.ndarray:
    """Index of the domain region strictly containing each point, -1 for none.

    The regions' polygons (``domain.regions``) decide, except within ``CHORD_BAND`` chord
    errors of a curve, where the exact curve does: the side of the nearest curve point (its
    tangent's left or right) names the region.  The polygons' chord errors reach 1e-4 of a
    unit domain on curved walls (2.9 degrees of turn per segment), ten layer thicknesses of a
    1e-5 boundary layer: the seeding placed layer sites beyond the wall, which recovery then
    dropped, and none where the polygon cut into the domain (campaign seed 89: 3,129 sites
    lost, 2,775 refinement insertions to fill the band).  A nearest point at an end of an
    open curve (a corner) leaves the polygon's answer."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    out = np.full(len(xy), -1, dtype=np.int64)
    for k, poly in enumerate(domain.regions):
        free = out < 0
        if not free.any():
            break
        hit = contains_points(poly, xy[free])
        out[np.flatnonzero(free)[hit]] = k
    band = CHORD_BAND * getattr(domain, "chord_error", np.zeros(0))
    if not len(xy) or not len(band) or not band.max() > 0.0:
        return out
    if domain not in _BANDS:
        _BANDS[domain] = _CurveBand(domain, band)
    near_curves = _BANDS[domain]
    near = near_curves.near(xy)
    if not len(near):
        return out
    d, foot, tangent, cid, t = near_curves.projector.locate(xy[near])
    ends, closed = near_curves.ends, near_curves.closed
    inner = closed[cid] | ((t > ends[cid, 0]) & (t < ends[cid, 1]))
    rel = xy[near] - foot
    side = tangent[:, 0] * rel[:, 1] - tangent[:, 1] * rel[:, 0]
    take = inner & (d <= band[cid]) & (side != 0.0)
    left = np.asarray(domain.curve_left_region, dtype=np.int64)[cid]
    right = np.asarray(domain.curve_right_region, dtype=np.int64)[cid]
    out[near[take]] = np.where(side > 0.0, left, right)[take]
    return out


def inside_domain(domain, xy: np.ndarray) -> np.ndarray:
    """Which points lie strictly inside one of the domain's regions."""
    return region_of(domain, xy) >= 0


def _thin(n: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Thinning: a maximal subset of the ``n`` points with no two of the close pairs ``(i, j)``
    (each pair once or both ways, self-pairs allowed).

    Vectorised rounds of a maximal-independent-set construction on the graph of close
    pairs: a point is kept when its priority beats every undecided neighbour's, and its
    neighbours are dropped.  Priorities are a fixed pseudo-random permutation of the input
    order, so the result is deterministic and the rounds are few (about log n).
    """
    sel = i != j
    i, j = np.concatenate([i[sel], j[sel]]), np.concatenate([j[sel], i[sel]])   # both ways
    prio = np.random.default_rng(0).permutation(n)
    state = np.zeros(n, dtype=np.int8)          # 0 undecided, 1 kept, -1 dropped
    while True:
        live = (state[i] == 0) & (state[j] == 0)
        i, j = i[live], j[live]
        best = np.full(n, n, dtype=np.int64)
        np.minimum.at(best, i, prio[j])
        win = (state == 0) & (prio < best)
        if not win.any():
            break
        state[win] = 1
        state[j[win[i]]] = -1
    state[state == 0] = 1                       # no undecided neighbour left
    return state == 1


def _clear_of(X: np.ndarray, M: np.ndarray, fixed: np.ndarray, fixed_metrics: np.ndarray,
              radius: float) -> np.ndarray:
    """Mask of the points of X (tensors M) at least ``radius`` from every fixed site, in
    either metric (what :func:`interior_sites` guarantees of its sites)."""
    keep = np.ones(len(X), dtype=bool)
    if not len(fixed) or not len(X):
        return keep
    r2 = radius * radius
    qi, _ = SiteIndex(fixed, fixed_metrics).pairs_within(X, np.full(len(X), r2))
    keep[qi] = False
    _, w = SiteIndex(X, M).pairs_within(fixed, np.full(len(fixed), r2))
    keep[w] = False
    return keep


def interior_sites(domain, metric, fixed: np.ndarray, fixed_metrics: np.ndarray,
                   spacing_min: float = SPACING_MIN, clearance: float = 0.8,
                   candidate_spacing: float = CANDIDATE_SPACING,
                   guard: Optional[Tuple[np.ndarray, np.ndarray]] = None, with_tensors: bool = False):
    """Interior sites about one metric unit apart, clear of the ``fixed`` (curve) sites.

    ``guard`` = (points z on the curve edges, squared metric radii r2): a candidate closer
    than ``sqrt(r2)`` to some ``z``, in its own metric, encroaches that curve edge and is
    dropped.  With ``with_tensors`` the result is ``(sites, their tensors)``: the metric was
    evaluated at every candidate, so the caller need not evaluate it at the sites again.
    """
    X, MX = _interior_sites(domain, metric, fixed, fixed_metrics, spacing_min, clearance, candidate_spacing, guard)
    return (X, MX) if with_tensors else X


def _interior_sites(domain, metric, fixed: np.ndarray, fixed_metrics: np.ndarray, spacing_min: float,
                    clearance: float, candidate_spacing: float, guard: Optional[Tuple[np.ndarray, np.ndarray]]
                    ) -> Tuple[np.ndarray, np.ndarray]:
    """:func:`interior_sites` with their tensors."""
    leaves = np.vstack(_leaves(metric, domain.bbox))
    Mc = np.asarray(metric(leaves[:, :2]), dtype=float)
    # leaves many metric units wide get the unit lattice itself (already well spaced: only
    # their seams need thinning); narrow ones the finer candidate lattice
    h_small = 1.0 / np.sqrt(np.linalg.eigvalsh(Mc)[:, 1])
    wide = 2.0 * leaves[:, 2] / h_small >= WIDE_LEAF
    spacing = np.where(wide, 1.0, candidate_spacing)
    X = _lattices(leaves, Mc, spacing)
    X = X[inside_domain(domain, X)] if len(X) else X
    if not len(X):
        return X, np.zeros((0, 2, 2))
    MX = np.asarray(metric(X), dtype=float)
    # one index of the candidates and the fixed sites, one search of its close pairs: the
    # candidates' pairs with fixed sites (both ways) are the clearance test, their pairs with
    # each other the thinning's graph (a SiteIndex and two searches for the clearance, another
    # index and search for the thinning were 0.2 of 0.4 s CPU of the seeding on tanh_front)
    n = len(X)
    index = SiteIndex(np.vstack([X, fixed]), np.concatenate([MX, fixed_metrics]))
    r = max(clearance, spacing_min)
    r2 = r * r
    qi, w = index.pairs_within(index.P, np.full(len(index.P), r2))
    if clearance != spacing_min:   # the exact test again, at each pair's own radius
        near = dist2(index.P[qi], index.P[w], index.M[w]) < np.where((qi < n) & (w < n), spacing_min,
                                                                     clearance) ** 2
        qi, w = qi[near], w[near]
    mixed = (qi < n) != (w < n)
    keep = np.ones(n, dtype=bool)
    keep[np.where(qi < n, qi, w)[mixed]] = False
    if guard is not None and len(guard[0]):
        _, hit = index.pairs_within(*guard)
        keep[hit[hit < n]] = False
    new_id = np.cumsum(keep) - 1
    inner = (qi < n) & (w < n)
    qi, w = qi[inner], w[inner]
    both = keep[qi] & keep[w]
    X, MX = X[keep], MX[keep]
    kept = _thin(len(X), new_id[qi[both]], new_id[w[both]])
    return X[kept], MX[kept]
