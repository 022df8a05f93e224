"""Nearest points on a set of parametric curves, vectorised.

Curves follow the protocol of :mod:`anisomesh.geometry.base` (only ``point``,
``derivative``, ``t0``, ``t1`` are required; ``second_derivative`` is used when present).
Each curve is sampled densely in its parameter.  For each query a KD-tree over the samples
gives the nearest sample, coarse to fine (:class:`_Level`): a query far from the curves
compared with a level's sample spacing takes that level's nearest sample, only the nearer
ones descend to the denser samples (a single tree of 20,001 samples along a curve took
54 us per query far from it, the k-d tree visiting many thin cells at nearly equal
distances: 45 s to grade a boundary layer's background grid of a million nodes);
projecting the query onto the two polyline segments at that sample gives a first parameter
(error of the order of the chord sagitta), and a few vectorised Newton steps on
``|c(t) - p|^2`` on the exact curve finish it (second derivative exact, or by central
differences of ``derivative``; Gauss-Newton where that Hessian is not positive; each step
kept inside the parameter bracket of the neighbouring samples; one evaluation of the curve's
``jet`` per step where the curve has one, see :mod:`anisomesh.geometry.base`).

Curves with a closed-form nearest point (``nearest_params(points)``: segments and circular
arcs) skip the Newton steps; a projector onto at most :data:`CLOSED_FORM_CURVES` such curves
(a hole's circle, a wall's few segments) skips the samples too and projects onto each curve,
keeping the nearest foot.  On the ``boundary_layer_hole`` bench case the k-d tree queries and
the Newton steps onto its circle were each about half of the layer's 85k projections, 0.3 s
of a 1 s run.
"""
from __future__ import annotations

from typing import Callable, Optional, Sequence, Tuple

import numpy as np
from scipy.spatial import cKDTree

#: samples per curve: about SAMPLES_PER_SIZE per reference size of polyline length, clipped
SAMPLES_PER_SIZE = 8
MIN_SAMPLES, MAX_SAMPLES = 65, 20001
#: a query at least this many sample spacings of a level from that level's nearest sample
#: takes it (the foot lies between its neighbours); nearer queries descend a level
FAR_SPACINGS = 8.0
#: each coarser level keeps every this-many-th sample of the next
LEVEL_STRIDE = 8
#: a projection of at least this many points is kept (read-only) until the projector's next
#: call, for a second user of the projector asking for the same points: a boundary layer and
#: its curve-conforming bound (:mod:`.conformity`) share one projector, and the gradation
#: grid evaluates both at its million nodes (campaign seed 89: 3.7 s of projection each)
SHARED_POINTS = 10_000
#: a projector onto at most this many curves, each with a closed form of its nearest point,
#: projects onto all of them instead of searching samples (the cost grows with the count)
CLOSED_FORM_CURVES = 8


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


def jet(curve, t: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``curve``'s point, first and second derivative at parameters ``t``, each ``(N, 2)``:
    its own ``jet`` when it has one (one pass that shares the work), else ``point``,
    ``derivative`` and :func:`second_derivative`."""
    t = np.asarray(t, float).reshape(-1)
    own = getattr(curve, "jet", None)
    if own is not None:
        return tuple(np.asarray(v, float).reshape(-1, 2) for v in own(t))
    return (np.asarray(curve.point(t), float).reshape(-1, 2), np.asarray(curve.derivative(t), float).reshape(-1, 2),
            second_derivative(curve, t))


def _strides(n: int) -> list:
    """Sample strides of the levels, coarsest first, down to 1: each ``LEVEL_STRIDE`` times
    the next, the coarsest still with about ``LEVEL_STRIDE`` samples on the longest curve."""
    strides = [1]
    while n // (strides[-1] * LEVEL_STRIDE) >= LEVEL_STRIDE:
        strides.append(strides[-1] * LEVEL_STRIDE)
    return strides[::-1]


class _Level:
    """Every ``stride``-th sample of each curve (its last one included), with a k-d tree,
    each sample's neighbours along its curve and the largest gap between neighbours."""

    def __init__(self, t: np.ndarray, xy: np.ndarray, curve: np.ndarray, counts: Sequence[int], stride: int,
                 along: np.ndarray):
        keep, prev, nxt, base, at = [], [], [], 0, 0
        for n in counts:
            idx = np.unique(np.append(np.arange(0, n, stride), n - 1)) + base
            local = at + np.arange(len(idx))
            keep.append(idx)
            prev.append(np.maximum(local - 1, at))
            nxt.append(np.minimum(local + 1, at + len(idx) - 1))
            base, at = base + n, at + len(idx)
        sel = np.concatenate(keep)
        self.t, self.xy, self.curve = t[sel], xy[sel], curve[sel]
        self.prev, self.next = np.concatenate(prev), np.concatenate(nxt)
        self.spacing = float(np.hypot(*(self.xy[self.next] - self.xy).T).max())
        #: the longest stretch of the finest polyline between neighbours (``along``: its
        #: length from each curve's start at every sample)
        self.arc = float((along[sel][self.next] - along[sel]).max())
        self.tree = cKDTree(self.xy)

    def polyline_guess(self, pts: np.ndarray, i: np.ndarray):
        """Parameter of the nearest point on the two polyline segments around sample ``i``,
        and the parameter bracket ``[t(prev), t(next)]``."""
        a, b = self.prev[i], self.next[i]
        P, A, B = self.xy[i], self.xy[a], self.xy[b]
        best_t = self.t[i].copy()
        best_d = np.full(len(pts), np.inf)
        for Q, j in ((A, a), (B, b)):
            e = Q - P
            ee = _dot(e, e)
            s = np.clip(np.where(ee > 0, _dot(pts - P, e) / np.where(ee > 0, ee, 1.0), 0.0), 0.0, 1.0)
            r = P + s[:, None] * e - pts
            d = _dot(r, r)
            better = d < best_d
            best_d = np.where(better, d, best_d)
            best_t = np.where(better, self.t[i] + s * (self.t[j] - self.t[i]), best_t)
        return best_t, self.t[a], self.t[b]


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
        #: the last projection of SHARED_POINTS points or more: (points, result), or None
        self._kept: Optional[Tuple[np.ndarray, tuple]] = None
        #: which curves have a closed-form nearest point (``nearest_params``)
        self._closed_form = np.array([callable(getattr(c, "nearest_params", None)) for c in self.curves])
        #: project onto every curve in closed form, without the samples
        self._direct = bool(self._closed_form.all()) and len(self.curves) <= CLOSED_FORM_CURVES
        if self._direct:   # no samples: _direct_locate projects onto each curve
            return
        ts, pts, ids, counts = [], [], [], []
        for k, c in enumerate(self.curves):
            t0, t1 = float(c.t0), float(c.t1)
            probe = np.asarray(c.point(np.linspace(t0, t1, 257)), dtype=float)
            length = float(np.hypot(*np.diff(probe, axis=0).T).sum())
            n = int(np.clip(np.ceil(SAMPLES_PER_SIZE * length / spacing) + 1, MIN_SAMPLES, MAX_SAMPLES))
            t = np.linspace(t0, t1, n)
            ts.append(t)
            pts.append(np.asarray(c.point(t), dtype=float))
            ids.append(np.full(n, k))
            counts.append(n)
        t, xy, curve = np.concatenate(ts), np.concatenate(pts), np.concatenate(ids)
        self._ends = np.array([[float(c.t0), float(c.t1)] for c in self.curves])
        first, last = np.cumsum(counts) - counts, np.cumsum(counts) - 1
        self._closed = np.hypot(*(xy[first] - xy[last]).T) <= 1e-12 * max(1.0, float(np.abs(xy).max()))
        #: sample levels, coarsest first; the last holds every sample
        step = np.hypot(*np.diff(xy, axis=0).T)
        step[first[1:] - 1] = 0.0                       # no step from one curve to the next
        along = np.concatenate([[0.0], np.cumsum(step)])
        self._levels = [_Level(t, xy, curve, counts, stride, along)
                        for stride in _strides(max(counts))]

    def project(self, points: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """For ``(N, 2)`` points: ``(distance, foot, tangent, curve)``.

        ``foot`` is the nearest curve point ``(N, 2)``, ``tangent`` the curve derivative there
        (not normalised), ``curve`` the index of the nearest curve.
        """
        return self.locate(points)[:4]

    def distance_floor(self, points: np.ndarray,
                       settled: Optional[Callable[[np.ndarray, np.ndarray], np.ndarray]] = None) -> np.ndarray:
        """A lower bound of each point's distance to the curves, ``(N,)``, from k-d tree
        queries of the samples, coarse to fine as :meth:`locate` descends: the nearest curve
        point lies on the curve between two neighbouring samples of a level, within half
        that stretch of one of them, so the distance is at least the nearest sample's less
        the level's longest stretch (:attr:`_Level.arc`, measured on the finest polyline;
        taken whole, not half, for the chords' shortfall).  A point far from a level's
        samples compared with their spacing takes that level's bound.  A point nearer to a
        coarser level's sample than a level's far distance is not taken there (its distance
        to the level's samples is no larger), so that level's tree is not asked (as in
        :meth:`_guess`; near a wall the intermediate levels were 40% of the floor's cost).
        ``settled(ids, d)``, if given, says which of the points ``ids``, whose distances are at
        most ``d`` (a level's nearest sample is a curve point), need no tighter bound: those
        keep the level's bound and descend no further (a boundary layer's points near its
        wall, which the cap evaluates whatever their floor).  A projector onto a few
        closed-form curves gives the distance itself."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        if self._direct:
            return self._direct_locate(pts)[0]
        out = np.empty(len(pts))
        todo = np.arange(len(pts))
        bound = np.full(len(pts), np.inf)
        last = len(self._levels) - 1
        for k, level in enumerate(self._levels):
            far = FAR_SPACINGS * level.spacing
            ask = todo if k == last else todo[bound[todo] >= far]
            if not len(ask):
                continue
            dist = level.tree.query(pts[ask])[0]
            bound[ask] = dist
            take = np.full(len(ask), k == last) | (dist >= far)
            if settled is not None and k < last:
                take |= settled(ask, dist)
            out[ask[take]] = np.maximum(dist[take] - level.arc, 0.0)
            left = np.ones(len(pts), dtype=bool)
            left[ask[take]] = False
            todo = todo[left[todo]]
            if not len(todo):
                break
        return out

    def locate(self, points: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`project`'s ``(distance, foot, tangent, curve)`` and the foot's parameter on
        its curve, ``(N,)``.  A foot found from a coarse level that ends on its bracket's
        bound (the foot lies beyond it: a closed curve's seam, say) is found again from the
        finest level.  The result of a call with ``SHARED_POINTS`` points or more is kept,
        read-only, and returned again if the next call asks for the same points."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        kept, self._kept = self._kept, None
        if kept is not None and kept[0].shape == pts.shape and np.array_equal(kept[0], pts):
            return kept[1]
        out = self._locate(pts)
        if len(pts) >= SHARED_POINTS:
            for a in out:
                a.flags.writeable = False
            self._kept = (pts.copy(), out)
        return out

    def _locate(self, pts: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`locate` without the kept projection."""
        if self._direct:
            return self._direct_locate(pts)
        t, lo, hi, cid, depth = self._guess(pts, 0)
        foot, tan, t = self._feet(pts, t, lo, hi, cid)
        redo = np.flatnonzero((depth < len(self._levels) - 1) & self._beyond(t, lo, hi, cid))
        if len(redo):
            t2, lo2, hi2, cid[redo], _ = self._guess(pts[redo], len(self._levels) - 1)
            foot[redo], tan[redo], t[redo] = self._feet(pts[redo], t2, lo2, hi2, cid[redo])
        return np.hypot(*(foot - pts).T), foot, tan, cid, t

    def _direct_locate(self, pts: np.ndarray):
        """:meth:`locate` onto a few closed-form curves: the nearest point of each, the
        nearest of them (the first curve on a tie)."""
        best = np.full(len(pts), np.inf)
        foot, t = np.empty((len(pts), 2)), np.empty(len(pts))
        cid = np.zeros(len(pts), dtype=np.int64)
        for k, c in enumerate(self.curves):
            tk = np.asarray(c.nearest_params(pts), dtype=float)
            xy = np.asarray(c.point(tk), dtype=float).reshape(-1, 2)
            r = xy - pts
            d2 = _dot(r, r)
            nearer = d2 < best
            best[nearer], foot[nearer], t[nearer], cid[nearer] = d2[nearer], xy[nearer], tk[nearer], k
        tan = np.empty((len(pts), 2))
        for k, c in enumerate(self.curves):
            sel = np.flatnonzero(cid == k) if len(self.curves) > 1 else np.arange(len(pts))
            if len(sel):
                tan[sel] = np.asarray(c.derivative(t[sel]), dtype=float).reshape(-1, 2)
        return np.hypot(*(foot - pts).T), foot, tan, cid, t

    def _beyond(self, t: np.ndarray, lo: np.ndarray, hi: np.ndarray, cid: np.ndarray) -> np.ndarray:
        """Which feet ``t`` stopped on a bound of their bracket ``[lo, hi]`` that is not an
        end of an open curve (the true foot may lie past it); a closed-form foot never does."""
        ends, closed = self._ends[cid], self._closed[cid]
        return ~self._closed_form[cid] & (((t <= lo) & ((lo > ends[:, 0]) | closed))
                                          | ((t >= hi) & ((hi < ends[:, 1]) | closed)))

    def _guess(self, pts: np.ndarray, start: int):
        """First parameters of the feet of ``pts``, from the levels ``start`` on: ``(t, lo,
        hi, curve, level)``, ``[lo, hi]`` the bracket Newton stays in, ``level`` the one used."""
        n = len(pts)
        t, lo, hi = np.empty(n), np.empty(n), np.empty(n)
        cid, depth = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
        todo = np.arange(n)
        # an upper bound of each query's distance to the samples of the levels not yet
        # queried: each level holds the samples of the coarser ones, so a query nearer
        # than FAR_SPACINGS spacings to a coarser level's sample would descend from the
        # finer level too, and skips its k-d tree
        bound = np.full(n, np.inf)
        last = len(self._levels) - 1
        for k in range(start, len(self._levels)):
            level = self._levels[k]
            far = FAR_SPACINGS * level.spacing
            ask = todo if k == last else todo[bound[todo] >= far]
            if not len(ask):
                # every query left is near a coarser level's sample: this level's tree and
                # bookkeeping are skipped (a call of the refiner's, a point or two near a
                # wall, paid about 0.1 ms per empty step: a second of seed 361's 64 s)
                continue
            dist, i = level.tree.query(pts[ask])
            bound[ask] = dist
            # far from the curves compared with the spacing: the nearest sample of this
            # level lies next to the foot (or on a branch as near within the sampling error)
            take = np.full(len(ask), k == last) | (dist >= far)
            if not take.any():
                continue
            sel, i = ask[take], i[take]
            t[sel], lo[sel], hi[sel] = level.polyline_guess(pts[sel], i)
            cid[sel], depth[sel] = level.curve[i], k
            left = np.ones(n, dtype=bool)
            left[sel] = False
            todo = todo[left[todo]]
            if not len(todo):
                break
        return t, lo, hi, cid, depth

    def _feet(self, pts: np.ndarray, t: np.ndarray, lo: np.ndarray, hi: np.ndarray, cid: np.ndarray):
        """Newton from ``t`` on each point's curve ``cid``: ``(foot, tangent, t)``.  A coarser
        level's guess is further from the foot: two more steps per level (Newton doubles the
        digits; the steps stop once none improves)."""
        foot, tan, t = np.empty((len(pts), 2)), np.empty((len(pts), 2)), t.copy()
        if len(self.curves) == 1:
            groups = [(0, slice(None))]
        else:
            groups = [(int(k), np.flatnonzero(cid == k)) for k in np.unique(cid)]
        steps = self.newton_steps + 2 * (len(self._levels) - 1)
        for k, sel in groups:
            c = self.curves[k]
            if self._closed_form[k]:
                t[sel] = np.asarray(c.nearest_params(pts[sel]), dtype=float)
                foot[sel] = np.asarray(c.point(t[sel]), dtype=float).reshape(-1, 2)
                tan[sel] = np.asarray(c.derivative(t[sel]), dtype=float).reshape(-1, 2)
            else:
                foot[sel], tan[sel], t[sel] = self._newton(c, pts[sel], t[sel], lo[sel], hi[sel], steps)
        return foot, tan, t

    def _newton(self, c, p: np.ndarray, t: np.ndarray, lo: np.ndarray, hi: np.ndarray, steps: int):
        """At most ``steps`` of Newton on |c(t) - p|^2 from ``t``, clamped to ``[lo, hi]``;
        returns foot, tangent, parameter.  A point whose step did not bring it nearer would
        take the same step again: it leaves the iteration (most points converge in two or
        three of the steps, and the curve evaluations are most of the projection's cost).
        Each step evaluates the curve's :func:`jet` once, at the new parameters: the point
        decides whether the step is kept, the derivatives serve the next step (and the last
        one's tangent), which halves the evaluations of a B-spline's basis."""
        t = t.copy()
        xy, dv, d2 = jet(c, t)
        todo = np.arange(len(t))
        for _ in range(steps):
            tt, pp, r, d1, dd = t[todo], p[todo], xy[todo] - p[todo], dv[todo], d2[todo]
            gn = _dot(d1, d1)
            hh = gn + _dot(dd, r)
            hh = np.where(hh > 0.0, hh, gn)  # Gauss-Newton where Newton's is not convex
            step = np.where(hh > 0.0, _dot(d1, r) / np.where(hh > 0.0, hh, 1.0), 0.0)
            t_new = np.clip(tt - step, lo[todo], hi[todo])
            xy_new, dv_new, d2_new = jet(c, t_new)
            better = _dot(xy_new - pp, xy_new - pp) < _dot(r, r)
            todo = todo[better]
            t[todo], xy[todo], dv[todo], d2[todo] = t_new[better], xy_new[better], dv_new[better], d2_new[better]
            if not len(todo):
                break
        return xy, dv, t
