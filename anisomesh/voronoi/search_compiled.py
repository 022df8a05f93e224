"""The pair search of :meth:`.search.SiteIndex.pairs_within` (without padding) as a compiled loop.

The numpy search visits the index's buckets one by one: it gathers the queries of a bucket's
neighbourhood, builds a k-d tree of them in the bucket's mapped coordinates and joins it with
the bucket's tree, then makes the exact test.  Its cost is numpy and scipy calls per bucket
(about 20 of them; the seeding's search of its candidates' close pairs on ``scale_10k``,
149 buckets and 21k candidates, took 0.18 s).  With numba (optional, ``anisomesh.accel``)
:func:`compiled_pairs` makes the same search in one compiled call:

- per bucket, the queries of the grid cells that meet its box grown by the largest reach
  (``sqrt(max r2) stretch``, one cell more on each side than the rounding of the cell index
  could need), kept when their own reach puts them in the box;
- the bucket's sites mapped by ``F_B`` (relative to the box's corner) and sorted into square
  cells of side ``R = sqrt(max r2 / c_B)``, grown by ``1e-12 R + 64 eps extent`` for the
  rounding of the mapped coordinates (the numpy search's pad of its k-d radius): the cells'
  keys go in a hash table (a bucket's sites fill a thin band of its tile's mapped image, so
  a dense grid of it would be mostly empty; bisections of sorted keys cost 70 ns per lookup
  in mispredicted branches), and the sites are laid out cell by cell, contiguous for the
  exact tests (a counting sort by slot: numba's ``argsort`` added 3.5 s to the compilation);
- each query's mapped point looks up the sites of the 3 x 3 cells about its own, and every
  one of them takes the exact test of :meth:`.search.SiteIndex._dist2`, the same
  operations in the same order.

A site ``w`` of the bucket with ``d_w(q)^2 < r2`` has ``|F_B (q - w)|^2 <= d_w(q)^2 / c_B <
R^2`` (``c_B`` the smallest eigenvalue of ``F_B^-1 M_w F_B^-1`` over the bucket, shrunk for
its rounding), so it lies in one of those cells: the search returns exactly the pairs that
pass the exact test, the set the numpy search returns (``tests/test_search.py`` compares
them).  Only the order differs, and no caller depends on it (they set masks or flags from
the pairs, or build the thinning's graph).  Without numba :func:`compiled_pairs` returns
None and the numpy search runs.
"""
from __future__ import annotations

import math
from typing import Callable, Optional

import numpy as np

from .. import accel

EPS = float(np.finfo(float).eps)

# the compiled helpers, set by compiled_pairs() (numba resolves these globals when it compiles
# the kernel, at its first call)
_grow: Optional[Callable] = None
_hash: Optional[Callable] = None


def _grown(buf, n):
    """``buf`` with room for at least ``n`` items (doubled), its first items kept."""
    if n <= buf.shape[0]:
        return buf
    out = np.empty(max(n, 2 * buf.shape[0]), buf.dtype)
    out[: buf.shape[0]] = buf
    return out


#: 2^64 / golden ratio (0x9E3779B97F4A7C15) as a signed 64-bit integer: a literal beyond
#: int64 would be typed uint64 by some numba versions, and int64 * uint64 is a float
FIBONACCI = -7046029254386353131


def _slot(key, mask):
    """The first slot of ``key`` (>= 0) in an open-addressing table of ``mask + 1`` slots
    (Fibonacci hashing; the product wraps around in 64 bits)."""
    return ((key * FIBONACCI) >> 17) & mask


def _bucket_pairs(qx, qy, r2, g_ox, g_oy, g_side, g_nx, g_ny, g_order, g_start,
                  sx, sy, sa, ss, sc, bids, bstart, f00, f01, f11, cb, lox, loy, hix, hiy, stretch):
    """All ``(query, site)`` with ``d_site(query)^2 < r2[query]`` over the buckets (module
    docstring).  ``g_*``: the query grid (:class:`.search._QueryGrid`); ``sx .. sc``: the
    sites' coordinates and components ``(a, M01 + M10, c)``; bucket ``b`` holds the sites
    ``bids[bstart[b]:bstart[b + 1]]``, with ``F_B = ((f00, f01), (f01, f11))``, ``c_B``, its
    box and its Euclidean reach per unit metric radius ``stretch``."""
    nq = qx.shape[0]
    out_q = np.empty(max(1024, 4 * nq), np.int64)
    out_w = np.empty(max(1024, 4 * nq), np.int64)
    n_out = 0
    cand = np.empty(nq, np.int64)
    root = np.sqrt(r2)
    r_top = 0.0
    for k in range(nq):
        r_top = max(r_top, root[k])
    for b in range(bstart.shape[0] - 1):
        s0, s1 = bstart[b], bstart[b + 1]
        m = s1 - s0
        if m == 0:
            continue
        ox, oy, st = lox[b], loy[b], stretch[b]
        reach = r_top * st
        # the grid cells meeting the box grown by the largest reach, one more on each side
        cx0 = int(max(math.floor((ox - reach - g_ox) / g_side) - 1, 0))
        cx1 = int(min(math.floor((hix[b] + reach - g_ox) / g_side) + 1, g_nx - 1))
        cy0 = int(max(math.floor((oy - reach - g_oy) / g_side) - 1, 0))
        cy1 = int(min(math.floor((hiy[b] + reach - g_oy) / g_side) + 1, g_ny - 1))
        if cx0 > cx1 or cy0 > cy1:
            continue
        nc = 0
        top = 0.0
        for cy in range(cy0, cy1 + 1):
            for cell in range(cy * g_nx + cx0, cy * g_nx + cx1 + 1):
                for t in range(g_start[cell], g_start[cell + 1]):
                    k = g_order[t]
                    rk = root[k] * st
                    if ox - rk <= qx[k] <= hix[b] + rk and oy - rk <= qy[k] <= hiy[b] + rk:
                        cand[nc] = k
                        nc += 1
                        top = max(top, r2[k])
        if nc == 0:
            continue
        a0, a1, a2 = f00[b], f01[b], f11[b]
        ux = np.empty(m)
        uy = np.empty(m)
        extent = 0.0
        for i in range(m):
            w = bids[s0 + i]
            dx, dy = sx[w] - ox, sy[w] - oy
            ux[i] = a0 * dx + a1 * dy
            uy[i] = a1 * dx + a2 * dy
            extent = max(extent, abs(ux[i]), abs(uy[i]))
        qu = np.empty(nc)
        qv = np.empty(nc)
        for i in range(nc):
            k = cand[i]
            dx, dy = qx[k] - ox, qy[k] - oy
            qu[i] = a0 * dx + a1 * dy
            qv[i] = a1 * dx + a2 * dy
            extent = max(extent, abs(qu[i]), abs(qv[i]))
        side = math.sqrt(top / cb[b])
        side = side * (1.0 + 1e-12) + 64.0 * EPS * max(extent, side)
        if not side > 0.0:   # zero radii at points that all coincide with the box's corner
            side = 1.0
        # the sites' cells, as keys of a row-major grid over their range
        ix = np.empty(m, np.int64)
        iy = np.empty(m, np.int64)
        for i in range(m):
            ix[i] = int(math.floor(ux[i] / side))
            iy[i] = int(math.floor(uy[i] / side))
        x0, x1, y0, y1 = ix.min(), ix.max(), iy.min(), iy.max()
        width = x1 - x0 + 1
        # each cell's key in an open-addressing table (its slot), then the sites laid out slot
        # by slot (a counting sort), contiguous for the exact tests: slot h holds the sites
        # run_lo[h]:run_hi[h]
        size = 8
        while size < 2 * m:
            size *= 2
        mask = size - 1
        table = np.full(size, -1, np.int64)
        slot = np.empty(m, np.int64)
        for i in range(m):
            key = (iy[i] - y0) * width + (ix[i] - x0)
            h = _hash(key, mask)
            while table[h] != -1 and table[h] != key:
                h = (h + 1) & mask
            table[h] = key
            slot[i] = h
        run_hi = np.zeros(size, np.int64)
        for i in range(m):
            run_hi[slot[i]] += 1
        run_lo = np.empty(size, np.int64)
        total = 0
        for h in range(size):
            run_lo[h] = total
            total += run_hi[h]
            run_hi[h] = run_lo[h]
        wx, wy, wa, ws, wc = np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m)
        wid = np.empty(m, np.int64)
        for i in range(m):
            t = run_hi[slot[i]]
            run_hi[slot[i]] += 1
            w = bids[s0 + i]
            wid[t], wx[t], wy[t], wa[t], ws[t], wc[t] = w, sx[w], sy[w], sa[w], ss[w], sc[w]
        for i in range(nc):
            k = cand[i]
            if n_out + m > out_q.shape[0]:   # room for every site of the bucket
                out_q = _grow(out_q, n_out + m)
                out_w = _grow(out_w, n_out + m)
            fx = math.floor(qu[i] / side)
            fy = math.floor(qv[i] / side)
            if fx < x0 - 1 or fx > x1 + 1 or fy < y0 - 1 or fy > y1 + 1:
                continue
            jx, jy = int(fx) - x0, int(fy) - y0
            for cell in range(9):
                row, col = jy + cell // 3 - 1, jx + cell % 3 - 1
                if row < 0 or row > y1 - y0 or col < 0 or col >= width:
                    continue
                want = row * width + col
                h = _hash(want, mask)
                while table[h] != -1 and table[h] != want:
                    h = (h + 1) & mask
                if table[h] == -1:
                    continue
                x, y, rk = qx[k], qy[k], r2[k]
                for t in range(run_lo[h], run_hi[h]):
                    dx, dy = x - wx[t], y - wy[t]
                    if wa[t] * dx * dx + ws[t] * dx * dy + wc[t] * dy * dy < rk:
                        out_q[n_out] = k
                        out_w[n_out] = wid[t]
                        n_out += 1
    return out_q[:n_out].copy(), out_w[:n_out].copy()


def _pairs_on_one_site(pairs: Callable) -> None:
    """Call ``pairs`` on one query at one unit-tensor site (compiles it, or loads it from
    numba's cache), with the argument types :meth:`.search.SiteIndex.pairs_within` passes."""
    one, zero, ids = np.ones(1), np.zeros(1), np.zeros(1, np.int64)
    pairs(zero, zero, one, 0.0, 0.0, 1.0, 1, 1, ids, np.array([0, 1], np.int64),
          zero, zero, one, zero, one, ids, np.array([0, 1], np.int64), one, zero, one, one,
          zero, zero, zero, zero, one)


#: the compiled :func:`_bucket_pairs` (``compiled_pairs()``), or None without numba
#: (``anisomesh.accel``) or when this numba cannot compile it (then a warning says so, once,
#: and numpy searches)
compiled_pairs = accel.Kernel(globals(), {"_grow": _grown, "_hash": _slot}, _bucket_pairs, _pairs_on_one_site,
                              "the site index's pair search")
