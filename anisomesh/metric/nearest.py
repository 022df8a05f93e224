"""Nearest points on a set of parametric curves, vectorised.

Curves follow the protocol of :mod:`anisomesh.geometry.base` (only ``point``,
``derivative``, ``t0``, ``t1`` are required; ``second_derivative`` is used when present).
Each curve is sampled densely in its parameter.  For each query a KD-tree over all samples
gives the nearest sample; projecting the query onto the two polyline segments at that sample
gives a first parameter (error of the order of the chord sagitta), and a few vectorised
Newton steps on ``|c(t) - p|^2`` on the exact curve finish it (second derivative exact, or by
central differences of ``derivative``; Gauss-Newton where that Hessian is not positive;
each step kept inside the parameter bracket of the neighbouring samples).
"""
from __future__ import annotations

from typing import Sequence, Tuple

import numpy as np
from scipy.spatial import cKDTree

#: samples per curve: about SAMPLES_PER_SIZE per reference size of polyline length, clipped
SAMPLES_PER_SIZE = 8
MIN_SAMPLES, MAX_SAMPLES = 65, 20001


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]


def second_derivative(curve, t: np.ndarray) -> np.ndarray:
    """``curve``'s second derivative at parameters ``t`` as ``(N, 2)``: its own
    ``second_derivative`` when it has one, else central differences of ``derivative``."""
    t = np.asarray(t, float).reshape(-1)
    second = getattr(curve, "second_derivative", None)
    if second is not None:
        return np.asarray(second(t), float).reshape(-1, 2)
    eps = 1e-6 * (float(curve.t1) - float(curve.t0))
    ta, tb = np.maximum(t - eps, curve.t0), np.minimum(t + eps, curve.t1)
    return (np.asarray(curve.derivative(tb), float).reshape(-1, 2)
            - np.asarray(curve.derivative(ta), float).reshape(-1, 2)) / (tb - ta)[:, None]


class CurveProjector:
    """Projection of points onto the nearest of ``curves``.

    ``spacing`` is a reference length (e.g. the tangential mesh size); samples are placed
    about ``spacing / SAMPLES_PER_SIZE`` apart in parameter-proportional steps, clipped to
    ``[MIN_SAMPLES, MAX_SAMPLES]`` per curve.
    """

    def __init__(self, curves: Sequence, spacing: float, newton_steps: int = 3):
        if not len(curves):
            raise ValueError("need at least one curve")
        self.curves = list(curves)
        self.newton_steps = newton_steps
        ts, pts, ids, prev, nxt = [], [], [], [], []
        base = 0
        for k, c in enumerate(self.curves):
            t0, t1 = float(c.t0), float(c.t1)
            probe = np.asarray(c.point(np.linspace(t0, t1, 257)), dtype=float)
            length = float(np.hypot(*np.diff(probe, axis=0).T).sum())
            n = int(np.clip(np.ceil(SAMPLES_PER_SIZE * length / spacing) + 1, MIN_SAMPLES, MAX_SAMPLES))
            t = np.linspace(t0, t1, n)
            idx = base + np.arange(n)
            ts.append(t)
            pts.append(np.asarray(c.point(t), dtype=float))
            ids.append(np.full(n, k))
            prev.append(np.maximum(idx - 1, base))
            nxt.append(np.minimum(idx + 1, base + n - 1))
            base += n
        self._t = np.concatenate(ts)
        self._xy = np.concatenate(pts)
        self._curve = np.concatenate(ids)
        self._prev, self._next = np.concatenate(prev), np.concatenate(nxt)
        self._tree = cKDTree(self._xy)

    def project(self, points: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """For ``(N, 2)`` points: ``(distance, foot, tangent, curve)``.

        ``foot`` is the nearest curve point ``(N, 2)``, ``tangent`` the curve derivative there
        (not normalised), ``curve`` the index of the nearest curve.
        """
        return self.locate(points)[:4]

    def locate(self, points: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`project`'s ``(distance, foot, tangent, curve)`` and the foot's parameter on
        its curve, ``(N,)``."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        _, i = self._tree.query(pts)
        t, lo, hi = self._polyline_guess(pts, i)
        cid = self._curve[i]
        foot = np.empty((len(pts), 2))
        tan = np.empty((len(pts), 2))
        if len(self.curves) == 1:
            groups = [(0, slice(None))]
        else:
            groups = [(int(k), np.flatnonzero(cid == k)) for k in np.unique(cid)]
        for k, sel in groups:
            foot[sel], tan[sel], t[sel] = self._newton(self.curves[k], pts[sel], t[sel], lo[sel], hi[sel])
        return np.hypot(*(foot - pts).T), foot, tan, cid, t

    def _polyline_guess(self, pts: np.ndarray, i: np.ndarray):
        """Parameter of the nearest point on the two polyline segments around sample ``i``,
        and the parameter bracket ``[t(prev), t(next)]``."""
        a, b = self._prev[i], self._next[i]
        P, A, B = self._xy[i], self._xy[a], self._xy[b]
        best_t = self._t[i].copy()
        best_d = np.full(len(pts), np.inf)
        for Q, j in ((A, a), (B, b)):
            e = Q - P
            ee = _dot(e, e)
            s = np.clip(np.where(ee > 0, _dot(pts - P, e) / np.where(ee > 0, ee, 1.0), 0.0), 0.0, 1.0)
            r = P + s[:, None] * e - pts
            d = _dot(r, r)
            better = d < best_d
            best_d = np.where(better, d, best_d)
            best_t = np.where(better, self._t[i] + s * (self._t[j] - self._t[i]), best_t)
        return best_t, self._t[a], self._t[b]

    def _newton(self, c, p: np.ndarray, t: np.ndarray, lo: np.ndarray, hi: np.ndarray):
        """Newton on |c(t) - p|^2 from ``t``, clamped to ``[lo, hi]``; returns foot, tangent,
        parameter."""
        xy = np.asarray(c.point(t), float).reshape(-1, 2)
        for _ in range(self.newton_steps):
            r = xy - p
            dv = np.asarray(c.derivative(t), float).reshape(-1, 2)
            d2 = second_derivative(c, t)
            gn = _dot(dv, dv)
            hh = gn + _dot(d2, r)
            hh = np.where(hh > 0.0, hh, gn)  # Gauss-Newton where Newton's is not convex
            step = np.where(hh > 0.0, _dot(dv, r) / np.where(hh > 0.0, hh, 1.0), 0.0)
            t_new = np.clip(t - step, lo, hi)
            xy_new = np.asarray(c.point(t_new), float).reshape(-1, 2)
            better = _dot(xy_new - p, xy_new - p) < _dot(r, r)
            t = np.where(better, t_new, t)
            xy = np.where(better[:, None], xy_new, xy)
            if not better.any():
                break
        tan = np.asarray(c.derivative(t), float).reshape(-1, 2)
        return xy, tan, t
