"""One pass of the gradation sweeps (``metric.gradation._Sweeps``) as a compiled loop.

The numpy sweeps cost numpy calls (about 40 per line relaxation, 60 us on a 600-node line),
not arithmetic.  With numba (optional, ``anisomesh.accel``) :func:`compiled_pass` runs a whole
pass, the 8 sweeps of ``_Sweeps.schedule`` over every line, node by node in one compiled
call, on the same arrays (``_Layout``) and with the same algebra (``metric.pencil``), so the
tensors, the ``modified``/``done`` stamps, the clock and the count of changed lines are
those of the numpy pass, bit for bit; a pipelined pair of diagonals (``sweep_pair``) is
mirrored step for step (one tick per batch, the first relaxation reading the row before the
second rewrites it).  Without numba it returns None and ``_Sweeps`` runs numpy.

A layout (the rows', the columns') is passed as a tuple: ``lines`` ``(3, n_lines, n + 2)``
with zero padding, ``mod`` ``(n_lines,)`` the last tick that changed each line,
``done`` ``(offsets, n_lines)`` the last tick each offset relaxed it, ``step``/``shift`` per
offset, ``length`` ``(offsets, n_lines)``, ``asq``/``a2`` ``(offsets, n)``.  ``schedule`` is
``(sweeps, 3)``: through the columns (1) or rows (0), the offset's index, the pipelined
second offset's index or -1.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from .. import accel
from .pencil import diagonal_divisor, exceeds, intersection_weights, pencil, straight_divisor

# the compiled helpers, set by compiled_pass() (numba resolves these globals when it compiles
# the callers, at their first call)
_straight = _diagonal = _pencil = _weights = _exceeds = _relax = None


def _relax_line(mine, other, mine_mod, other_mod, k, j, shift, length, asq, a2, across, clock,
                rtol, long_line):
    """Relax line ``k`` of ``mine`` from line ``j`` (nodes shifted by ``shift``), write every
    changed node to ``other`` too and stamp it with ``clock``; returns 1 if the line changed.
    The change test is the numpy path's: ``exceeds`` on lines of ``long_line`` nodes or more,
    else ``mu+ > 1 + rtol``."""
    n = mine.shape[2] - 2
    other_c = 2 - across
    factor = 1.0 + rtol
    changed = 0
    for p in range(n):
        s_a, s_b, s_c = mine[0, j, p + 1 + shift], mine[1, j, p + 1 + shift], mine[2, j, p + 1 + shift]
        s_across = s_a if across == 0 else s_c
        if shift == 0:
            d = _straight(s_across, length)
        else:
            s_other = s_a if other_c == 0 else s_c
            d = _diagonal(s_across, s_b, s_other, length, asq[p], a2[p])
        g_a, g_b, g_c = s_a / d, s_b / d, s_c / d
        t_a, t_b, t_c = mine[0, k, p + 1], mine[1, k, p + 1], mine[2, k, p + 1]
        if n >= long_line:
            if not _exceeds(t_a, t_b, t_c, g_a, g_b, g_c, factor):
                continue
            mu_p, det_g, root = _pencil(t_a, t_b, t_c, g_a, g_b, g_c)
        else:
            mu_p, det_g, root = _pencil(t_a, t_b, t_c, g_a, g_b, g_c)
            if not mu_p > factor:
                continue
        c_g, c_t = _weights(mu_p, det_g, root)
        new_a, new_b, new_c = c_g * g_a + c_t * t_a, c_g * g_b + c_t * t_b, c_g * g_c + c_t * t_c
        mine[0, k, p + 1], mine[1, k, p + 1], mine[2, k, p + 1] = new_a, new_b, new_c
        other[0, p, k + 1], other[1, p, k + 1], other[2, p, k + 1] = new_a, new_b, new_c
        other_mod[p] = clock
        changed = 1
    if changed:
        mine_mod[k] = clock
    return changed


def _sweep_pass(rows, cols, schedule, clock, rtol, long_line):
    """One pass (see the module docstring); ``rows`` and ``cols`` are the layouts' tuples
    ``(lines, mod, done, step, shift, length, asq, a2)``; returns ``(lines changed, clock)``."""
    changed = 0
    for s in range(schedule.shape[0]):
        through_columns = schedule[s, 0] == 1
        mine, other = (cols, rows) if through_columns else (rows, cols)
        lines, mod, done, step_, shift_, length, asq, a2 = mine
        other_lines, other_mod = other[0], other[1]
        across = 0 if through_columns else 2
        i0, i1 = schedule[s, 1], schedule[s, 2]
        n_lines = lines.shape[1]
        step = step_[i0]
        if i1 < 0:
            for t in range(n_lines - 1):
                k = 1 + t if step < 0 else n_lines - 2 - t
                if mod[k + step] >= done[i0, k]:
                    clock += 1
                    done[i0, k] = clock
                    changed += _relax(lines, other_lines, mod, other_mod, k, k + step, shift_[i0],
                                           length[i0, k], asq[i0], a2[i0], across, clock, rtol, long_line)
            continue
        for t in range(n_lines):   # the pipelined pair, as _Sweeps.sweep_pair
            k0 = 1 + t if step < 0 else n_lines - 2 - t
            k1 = k0 + step
            ok0 = 0 <= k0 < n_lines and 0 <= k0 + step < n_lines
            ok1 = t > 0
            need0 = ok0 and mod[k0 + step] >= done[i0, k0]
            need1 = ok1 and mod[k1 + step] >= done[i1, k1]
            if not (need0 or need1):
                continue
            clock += 1
            if ok0:
                done[i0, k0] = clock
                changed += _relax(lines, other_lines, mod, other_mod, k0, k0 + step, shift_[i0],
                                       length[i0, k0], asq[i0], a2[i0], across, clock, rtol, long_line)
            if ok1:
                done[i1, k1] = clock
                changed += _relax(lines, other_lines, mod, other_mod, k1, k1 + step, shift_[i1],
                                       length[i1, k1], asq[i1], a2[i1], across, clock, rtol, long_line)
    return changed, clock


def _compile_on_a_tiny_grid(sweep_pass: Callable) -> None:
    """Call ``sweep_pass`` on a 2 x 2 grid of unit tensors (compiles it, or loads it from
    numba's cache), with the argument types ``_Sweeps`` passes."""
    def layout(offsets: int):
        lines = np.zeros((3, 2, 4))
        lines[0, :, 1:3] = lines[2, :, 1:3] = 1.0
        flat = np.zeros((offsets, 2))
        return (lines, np.zeros(2, np.int64), np.full((offsets, 2), -1, np.int64),
                np.ones(offsets, np.int64), np.zeros(offsets, np.int64), flat + 0.1, flat.copy(), flat.copy())
    sweep_pass(layout(1), layout(1), np.array([[0, 0, -1], [1, 0, -1]], np.int64), 0, 3e-4, 512)


#: the compiled :func:`_sweep_pass` (``compiled_pass()``), or None without numba
#: (``anisomesh.accel``) or when this numba cannot compile it (then a warning says so, once,
#: and numpy runs)
compiled_pass = accel.Kernel(globals(), {"_straight": straight_divisor, "_diagonal": diagonal_divisor,
                                         "_pencil": pencil, "_weights": intersection_weights,
                                         "_exceeds": exceeds, "_relax": _relax_line},
                             _sweep_pass, _compile_on_a_tiny_grid, "the gradation sweeps")
