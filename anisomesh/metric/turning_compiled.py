"""The screen of the turning bound (``metric.turning._bound_pass``) as a compiled loop.

The screen evaluates the graded field at 10 points per candidate node (``turning.SCALES``, both
sides) and keeps the nodes where one of the bounds there exceeds the node's own tensor by
more than ``1 + TOL``; on ``shock_fine`` 98 % of 487k candidates are dropped.  In numpy those
evaluations (a cell search, a bilinear interpolation of the log tensors and a spectral
``exp`` per point, about 30 numpy calls each) cost more than the rest of the bound.  With
numba (optional, ``anisomesh.accel``) :func:`compiled_screen` computes the same largest gain
per node in one compiled call, with the same formulas (the field's ``eval_abc``, the gradation
law of ``turning._bounds``, ``metric.pencil``); without numba it returns None and the numpy
screen runs.

Only *which* nodes pass depends on the screen: the kept nodes' bounds are evaluated and
intersected by numpy either way, so the bound's tensors are the same bit for bit whenever the
two screens keep the same nodes.  They do: the two may differ in the last bits (``exp`` from
the C library against numpy's SIMD loops, ``sqrt(h^2 + b^2)`` for ``hypot``, the gradation
divisor's order; a relative 1e-12 at most, ``tests/test_turning.py``), the screen keeps every
node within ``pencil.SCREEN_MARGIN`` = 1e-6 below the threshold, and a node the bound changes
has a screen gain of at least ``1 + TOL`` (its gain against its own tensor bounds the gain of
the sequential intersections).  Measured (CPU, bound_turning): ``shock_fine`` 1.32 -> 0.83 s
(the screen 0.9 -> 0.40 s, about 80 ns per evaluation), ``scale_10k`` 0.32 -> 0.28 s.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .. import accel
from .pencil import pencil

# the compiled helpers, set by compiled_screen() (numba resolves these globals when it compiles
# _screen_gains, at its first call)
_pencil = _cell = None


def _cell_near(lines, t, j):
    """The index of the cell ``[lines[i], lines[i + 1]]`` holding ``t`` (``lines`` increasing,
    ``t`` clipped to them), as ``Graded.eval_abc``'s ``searchsorted(side="right") - 1``
    clipped to ``[0, len - 2]``, searched outwards from the cell ``j`` (galloping, then
    bisection): the points of a node's bounds lie near it, so this takes a few steps where a
    bisection of the whole line takes ten."""
    n = lines.shape[0]
    # bracket: lines[lo] <= t < lines[hi], with lo = -1 and hi = n standing for -inf and +inf
    if lines[j] <= t:
        lo, hi, step = j, j + 1, 1
        while hi < n and lines[hi] <= t:
            lo = hi
            step *= 2
            hi = min(lo + step, n)
    else:
        lo, hi, step = j - 1, j, 1
        while lo >= 0 and lines[lo] > t:
            hi = lo
            step *= 2
            lo = max(hi - step, -1)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if lines[mid] > t:
            hi = mid
        else:
            lo = mid
    return min(max(lo, 0), n - 2)


def _screen_gains(xs, ys, la, lb, lc, px, py, ex, ey, h1, ta, tb, tc, scales, log_beta, slack, node):
    """For each node ``k`` at ``(px, py)`` with tensor ``(ta, tb, tc)``, long direction ``(ex,
    ey)`` and size ``h1`` along it: the largest gain (``pencil``'s ``mu+``) over the bounds
    ``grow(M(y), x - y) / slack`` at ``y = x +/- s h1 e`` for ``s`` in ``scales``, ``M`` the
    field of log tensors ``(la, lb, lc)`` (flat, row ``i`` column ``j`` at ``i * nx + j``) on
    the grid lines ``xs``, ``ys``; ``node`` the flat grid index of each node (where the cell
    searches start; ``scales`` decreasing, taken nearest first)."""
    n = px.shape[0]
    nx = xs.shape[0]
    out = np.zeros(n)
    for k in range(n):
        best = 0.0
        for side in range(2):
            sign = 1.0 if side == 0 else -1.0
            i, j = min(node[k] // nx, ys.shape[0] - 2), min(node[k] % nx, nx - 2)
            for q in range(scales.shape[0] - 1, -1, -1):
                s = scales[q]
                vx = -sign * s * h1[k] * ex[k]          # x - y
                vy = -sign * s * h1[k] * ey[k]
                x = min(max(px[k] - vx, xs[0]), xs[nx - 1])
                y = min(max(py[k] - vy, ys[0]), ys[ys.shape[0] - 1])
                j = _cell(xs, x, j)
                i = _cell(ys, y, i)
                u = (x - xs[j]) / (xs[j + 1] - xs[j])
                v = (y - ys[i]) / (ys[i + 1] - ys[i])
                w00, w01, w10, w11 = (1 - u) * (1 - v), u * (1 - v), (1 - u) * v, u * v
                c00 = i * nx + j
                c01, c10 = c00 + 1, c00 + nx
                c11 = c10 + 1
                a = la[c00] * w00 + la[c01] * w01 + la[c10] * w10 + la[c11] * w11
                b = lb[c00] * w00 + lb[c01] * w01 + lb[c10] * w10 + lb[c11] * w11
                c = lc[c00] * w00 + lc[c01] * w01 + lc[c10] * w10 + lc[c11] * w11
                # exp of the symmetric [[a, b], [b, c]], as tensors.spectral_abc
                m, h = 0.5 * (a + c), 0.5 * (a - c)
                r = math.sqrt(h * h + b * b)
                lam_max = m + r
                det = a * c - b * b
                lam_min = det / lam_max if (det > 0.0 and m > 0.0) else m - r
                f1, f2 = math.exp(lam_max), math.exp(lam_min)
                mean, half = 0.5 * (f1 + f2), 0.5 * (f1 - f2)
                cp, sp = (h / r, b / r) if r > 0.0 else (1.0, 0.0)
                ga, gb, gc = mean + half * cp, half * sp, mean - half * cp
                d = math.sqrt(ga * vx * vx + 2.0 * gb * vx * vy + gc * vy * vy)
                grow = 1.0 + log_beta * d
                w = 1.0 / (grow * grow * slack)
                mu = _pencil(ta[k], tb[k], tc[k], ga * w, gb * w, gc * w)[0]
                if mu > best:
                    best = mu
        out[k] = best
    return out


def _screen_on_a_tiny_grid(screen: Callable) -> None:
    """Call ``screen`` on a 2 x 2 grid of unit tensors (compiles it, or loads it from numba's
    cache), with the argument types ``_bound_pass`` passes."""
    lines, zeros, one = np.array([0.0, 1.0]), np.zeros(4), np.ones(1)
    screen(lines, lines, zeros, zeros, zeros, 0.5 * one, 0.5 * one, one, 0.0 * one, 0.1 * one,
           one, 0.0 * one, one, np.array([1.0, 0.5]), 0.26, 1.3, np.zeros(1, np.int64))


#: the compiled :func:`_screen_gains` (``compiled_screen()``), or None without numba
#: (``anisomesh.accel``) or when this numba cannot compile it (then a warning says so, once,
#: and numpy screens)
compiled_screen = accel.Kernel(globals(), {"_pencil": pencil, "_cell": _cell_near}, _screen_gains,
                               _screen_on_a_tiny_grid, "the turning bound's screen")
