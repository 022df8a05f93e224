"""Fine polylines of curves: the sampled picture used for topology (shapely) and candidates.

A :class:`Polyline` holds increasing parameters ``t`` (n+1,), the exact curve points at them
and, per segment, an estimate of the chord error (the distance between the curve's point at
the middle parameter and the chord's midpoint).  The exact curve stays the reference: the
polyline only proposes where to look, and every decision is confirmed on the curve.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .ops import cumulative_turning

#: target tangent turning per polyline segment (radians): about 2.9 degrees
TURN_STEP = 0.05
#: segments per curve spent uniformly in arc length on top of the turning-driven ones
BASE_SEGMENTS = 16
MAX_SEGMENTS = 4096


@dataclass
class Polyline:
    """Sampled curve: ``t`` (n+1,), ``xy`` (n+1, 2), ``sag`` (n,) chord error estimates."""

    t: np.ndarray
    xy: np.ndarray
    sag: np.ndarray

    @property
    def n(self) -> int:
        return len(self.t) - 1


def _sag(curve, t: np.ndarray, xy: np.ndarray) -> np.ndarray:
    mid = np.asarray(curve.point(0.5 * (t[:-1] + t[1:])), dtype=float).reshape(-1, 2)
    return np.hypot(*(mid - 0.5 * (xy[:-1] + xy[1:])).T)


def build(curve, t: np.ndarray) -> Polyline:
    """Polyline of ``curve`` at the increasing parameters ``t``."""
    xy = np.asarray(curve.point(t), dtype=float).reshape(-1, 2)
    return Polyline(t, xy, _sag(curve, t, xy))


def initial(curve, probe: int = 256) -> Polyline:
    """Polyline with segments spread by arc length plus tangent turning (``TURN_STEP`` each)."""
    t, turn = cumulative_turning(curve, curve.t0, curve.t1, probe)
    xy = np.asarray(curve.point(t), dtype=float).reshape(-1, 2)
    chord = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    length = chord[-1] if chord[-1] > 0 else 1.0
    weight = turn / TURN_STEP + BASE_SEGMENTS * chord / length
    n = int(np.clip(np.ceil(weight[-1]), BASE_SEGMENTS, MAX_SEGMENTS))
    ts = np.interp(np.linspace(0.0, weight[-1], n + 1), weight, t)
    ts[0], ts[-1] = curve.t0, curve.t1
    ts = np.unique(ts)
    return build(curve, ts)


def refine(curve, poly: Polyline, segments: np.ndarray) -> Polyline:
    """``poly`` with the given segments bisected in parameter."""
    seg = np.unique(np.asarray(segments, dtype=int))
    mids = 0.5 * (poly.t[seg] + poly.t[seg + 1])
    return build(curve, np.sort(np.concatenate([poly.t, mids])))


def with_ends(poly: Polyline, start: np.ndarray, end: np.ndarray) -> Polyline:
    """Copy of ``poly`` whose first/last points are replaced by the shared vertex coordinates."""
    xy = poly.xy.copy()
    xy[0], xy[-1] = start, end
    return Polyline(poly.t, xy, poly.sag)
