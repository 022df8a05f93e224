"""Preprocessing of the curves into pieces that satisfy the seed paper's extra PRCG conditions.

The conditions are made true by splitting, never by asking the user, and every split is at a
parameter of the input curve (the pieces are exact sub-curves):

1. a closed curve is split into at least 3 pieces (no two pieces share both end points);
2. a piece whose total tangent turning exceeds ``max_turn`` is split at equal turning;
3. two pieces sharing both end points (a line and an arc, say) are split (the more curved);
4. a piece whose convex hull meets the hull of a non-adjacent piece (no shared vertex), or
   contains an isolated point, is split at half its arc length; the more curved (larger hull
   area) of two such pieces is split.  Rules 3-4 repeat until clean, at most ``MAX_ROUNDS``.

Hulls are those of ``HULL_SAMPLES + 1`` points on the piece (the sampled hull).
"""
from __future__ import annotations

from typing import Dict, List, Sequence, Tuple

import numpy as np
from scipy.optimize import brentq
from shapely.geometry import MultiPoint, Point

from .ops import cumulative_turning

MAX_ROUNDS = 16
HULL_SAMPLES = 32


def initial_splits(curve, closed: bool, max_turn: float, probe: int = 512) -> np.ndarray:
    """Sorted split parameters ``[t0, ..., t1]`` of a curve after rules 1 and 2."""
    t, turn = cumulative_turning(curve, curve.t0, curve.t1, probe)
    total = float(turn[-1])
    n = max(3 if closed else 1, int(np.ceil(total / max_turn - 1e-9)))
    if n == 1:
        return np.array([curve.t0, curve.t1], dtype=float)
    if total <= 1e-9:
        cut = curve.t0 + (curve.t1 - curve.t0) * np.arange(1, n) / n
    else:
        cut = np.array([_turning_point(curve, t, turn, total * k / n) for k in range(1, n)])
    return np.concatenate([[curve.t0], cut, [curve.t1]])


def _turning_point(curve, t: np.ndarray, turn: np.ndarray, goal: float) -> float:
    """Parameter where the accumulated turning reaches ``goal``.

    ``turn`` is accumulated over the probe steps ``t``; within a step the turning is taken as
    monotone (as ``cumulative_turning`` does), so the exact tangent angle is solved there.
    """
    k = int(np.clip(np.searchsorted(turn, goal, side="left") - 1, 0, len(t) - 2))
    rest = goal - turn[k]
    if rest <= 0.0:
        return float(t[k])
    d0 = np.asarray(curve.derivative(t[k]), dtype=float)
    a0 = np.arctan2(d0[1], d0[0])

    def excess(u: float) -> float:
        d = np.asarray(curve.derivative(u), dtype=float)
        return abs(np.angle(np.exp(1j * (np.arctan2(d[1], d[0]) - a0)))) - rest

    if excess(t[k + 1]) <= 0.0:
        return float(t[k + 1])
    return float(brentq(excess, t[k], t[k + 1], xtol=1e-15 * max(1.0, abs(t[k])), rtol=1e-15))


def _half_length(curve, ta: float, tb: float) -> float:
    t = np.linspace(ta, tb, HULL_SAMPLES + 1)
    xy = np.asarray(curve.point(t), dtype=float).reshape(-1, 2)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    return float(np.interp(0.5 * s[-1], s, t))


def _hull(curve, ta: float, tb: float):
    xy = np.asarray(curve.point(np.linspace(ta, tb, HULL_SAMPLES + 1)), dtype=float).reshape(-1, 2)
    return MultiPoint(xy).convex_hull


def refine(curves: Sequence, splits: List[np.ndarray], ends: np.ndarray, points: np.ndarray,
           tol: float) -> List[np.ndarray]:
    """Apply rules 3 and 4 to the per-curve split parameters (returned, new arrays)."""
    splits = [np.asarray(s, dtype=float) for s in splits]
    cache: Dict[Tuple[int, float, float], object] = {}
    for _ in range(MAX_ROUNDS):
        pieces: List[Tuple[int, float, float]] = []
        for c, s in enumerate(splits):
            pieces += [(c, float(a), float(b)) for a, b in zip(s[:-1], s[1:])]
        for key in pieces:
            if key not in cache:
                cache[key] = _hull(curves[key[0]], key[1], key[2])
        hulls = [cache[key] for key in pieces]
        area = np.array([h.area for h in hulls])
        box = np.array([h.bounds for h in hulls]).reshape(-1, 4)
        ids = _piece_vertices(pieces, splits, ends)
        split: Dict[int, bool] = {}
        overlap = ((box[:, None, 0] <= box[None, :, 2] + tol) & (box[None, :, 0] <= box[:, None, 2] + tol)
                   & (box[:, None, 1] <= box[None, :, 3] + tol) & (box[None, :, 1] <= box[:, None, 3] + tol))
        for p, q in zip(*np.nonzero(np.triu(overlap, 1))):
            shared = set(ids[p]) & set(ids[q])
            bigger = int(p if area[p] >= area[q] else q)
            if len(shared) == 2:
                split[bigger] = True
            elif not shared and max(area[p], area[q]) > 0.0 and hulls[p].distance(hulls[q]) <= tol:
                split[bigger] = True
        if len(points):
            inbox = ((points[None, :, 0] >= box[:, None, 0] - tol) & (points[None, :, 0] <= box[:, None, 2] + tol)
                     & (points[None, :, 1] >= box[:, None, 1] - tol) & (points[None, :, 1] <= box[:, None, 3] + tol))
            for p, i in zip(*np.nonzero(inbox)):
                if area[p] > 0.0 and hulls[p].distance(Point(*points[i])) <= tol:
                    split[int(p)] = True
        if not split:
            break
        for p in sorted(split):
            c, a, b = pieces[p]
            splits[c] = np.sort(np.append(splits[c], _half_length(curves[c], a, b)))
    return splits


def _piece_vertices(pieces, splits, ends) -> List[Tuple]:
    """A hashable name for the end points of every piece: a shared vertex id, or (curve, t)."""
    out = []
    for c, a, b in pieces:
        s = splits[c]
        na = ("v", int(ends[c, 0])) if a == s[0] else ("s", c, a)
        nb = ("v", int(ends[c, 1])) if b == s[-1] else ("s", c, b)
        out.append((na, nb))
    return out
