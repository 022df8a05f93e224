"""Graded line positions along one axis: the lines of a rectilinear background grid.

Given probe positions ``t_j`` with the spacing ``s_j`` each asks for (length units), the
spacing allowed at ``t`` is the lower envelope of cones

    s(t) = min(s_lin(t), min_j (s_j + rate * |t - t_j|)),

i.e. the requested spacings (interpolated linearly between the probes: ``s_lin``), let
grow linearly at ``rate`` (the gradation's ``ln beta``, the
rate at which graded sizes may grow).  Lines are placed so that consecutive lines are at
most ``refine`` envelope spacings apart in the sense of ``F(t) = ∫ dt / s(t)``: ``F`` is
computed exactly (``s`` is piecewise linear) and the lines split it into equal steps of at
most ``refine``.  Where ``s`` grows, a step of ``F = 1`` spans ``(e^rate - 1) / rate``
times the spacing at its start (1.14 at ``rate = ln 1.3``).  Their number is
``∫ dt / s / refine``: a 1e-7 spacing at one end and
rate 0.26 make about 60 lines over a unit length, not 10 million.
"""
from __future__ import annotations

from typing import Tuple

import numpy as np


def _pieces(t: np.ndarray, s: np.ndarray, rate: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linear pieces of the envelope over ``[t[0], t[-1]]``: ``(start, s at start, slope)``,
    each piece ending where the next starts.  ``t`` increasing.

    Between two probes the spacing asked for is interpolated linearly (the probes sample a
    field: two fine probes ask for fine spacing between them, a fine and a coarse one for a
    spacing that grows across); the cones of the probes are lines of slope ``rate``.  On
    interval ``k`` the envelope is the least of the interpolated spacing, the rising line
    ``rate t + A_k`` of the probes up to ``t_k`` and the falling line ``B_k - rate t`` of
    those from ``t_k+1``: at most four pieces between their crossings."""
    lo, hi = t[:-1], t[1:]
    sigma = np.diff(s) / np.diff(t)
    A = np.minimum.accumulate(s - rate * t)[:-1]
    B = np.minimum.accumulate((s + rate * t)[::-1])[::-1][1:]
    base0 = s[:-1] - sigma * lo             # interpolated spacing = base0 + sigma t
    with np.errstate(divide="ignore", invalid="ignore"):
        knees = np.stack([(A - base0) / (sigma - rate), (B - base0) / (sigma + rate),
                          (B - A) / (2.0 * rate)], axis=1)
    knees = np.where(np.isfinite(knees), knees, hi[:, None])
    knots = np.sort(np.concatenate([lo[:, None], np.clip(knees, lo[:, None], hi[:, None]), hi[:, None]],
                                   axis=1), axis=1)
    start, end = knots[:, :-1], knots[:, 1:]
    mid = 0.5 * (start + end)

    def lines(x):
        return np.stack([base0[:, None] + sigma[:, None] * x, rate * x + A[:, None], B[:, None] - rate * x])

    pick = np.argmin(lines(mid), axis=0)
    slope = np.stack([sigma, np.full(len(lo), rate), np.full(len(lo), -rate)], axis=1)
    slope = np.take_along_axis(slope, pick, axis=1)
    value = np.choose(pick, lines(start))
    return start.ravel(), value.ravel(), slope.ravel()


def _integral(t: np.ndarray, s: np.ndarray, rate: float):
    """The envelope's pieces and ``F`` at their starts (``F[-1]`` = ``∫ dt / s`` over all)."""
    start, value, slope = _pieces(np.asarray(t, float), np.asarray(s, float), float(rate))
    end = np.append(start[1:], t[-1])
    length = end - start
    with np.errstate(divide="ignore", invalid="ignore"):
        rising = slope != 0.0
        grown = np.where(rising, np.log1p(slope * length / value) / np.where(rising, slope, 1.0),
                         length / value)
    F = np.concatenate([[0.0], np.cumsum(np.where(length > 0.0, grown, 0.0))])
    return start, end, value, slope, F


def lines_needed(t: np.ndarray, s: np.ndarray, rate: float) -> float:
    """``∫ dt / s(t)``: how many lines one envelope spacing apart the interval takes."""
    return float(_integral(t, s, rate)[-1][-1])


def graded_lines(t: np.ndarray, s: np.ndarray, rate: float, refine: float, max_lines: int) -> np.ndarray:
    """Line positions from ``t[0]`` to ``t[-1]`` (both included) for probe positions ``t``
    (increasing) asking for spacings ``s`` > 0, the cone envelope growing at ``rate`` >= 0,
    consecutive lines at most ``refine`` times the envelope's spacing apart (spread evenly
    in ``F``), at most ``max_lines`` lines (then evenly in ``F``: uniformly coarser)."""
    start, end, value, slope, F = _integral(t, s, rate)
    n = int(min(max(1, np.ceil(F[-1] / refine)), max(1, max_lines - 1)))
    want = np.linspace(0.0, F[-1], n + 1)[1:-1]
    k = np.clip(np.searchsorted(F, want, side="right") - 1, 0, len(start) - 1)
    df, v0, sl = want - F[k], value[k], slope[k]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        step = np.where(sl != 0.0, v0 * np.expm1(sl * df) / np.where(sl != 0.0, sl, 1.0), v0 * df)
    inner = np.minimum(start[k] + step, end[k])
    return np.concatenate([[t[0]], inner, [t[-1]]])
