"""Validation of metric values: every tensor must be finite, symmetric and positive definite,
and the sizes must not vanish anywhere (:func:`check_vanishing`)."""
from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from ..errors import MetricError
from .fields import Constant

#: relative tolerance on the asymmetry |M01 - M10| / max|M|
SYMMETRY_RTOL = 1e-9


def check_metric(M: ArrayLike, points: ArrayLike) -> np.ndarray:
    """Return ``M`` as a float ``(N, 2, 2)`` array, or raise :class:`MetricError`.

    ``points`` are the ``(N, 2)`` points the tensors were evaluated at; the error names the
    first bad point (lowest index) and why: wrong shape, NaN/inf, not symmetric, or not
    positive definite.  ``error.point`` carries its coordinates.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    M = np.asarray(M, dtype=float)
    if M.shape != (len(pts), 2, 2):
        raise MetricError(f"metric returned shape {M.shape}, expected ({len(pts)}, 2, 2) "
                          f"for {len(pts)} points")
    if not len(pts):
        return M
    flat = M.reshape(len(pts), 4)
    bad_finite = ~np.isfinite(flat).all(axis=1)
    scale = np.abs(flat).max(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        bad_sym = np.abs(M[:, 0, 1] - M[:, 1, 0]) > SYMMETRY_RTOL * scale
        # the determinant test on the tensor divided by its largest entry: a * c - b * b of
        # tensors of sizes 1e-80 or 1e80 would overflow or underflow to a false "not PD"
        a, b, c = (v / np.where(scale > 0, scale, 1.0) for v in
                   (M[:, 0, 0], 0.5 * (M[:, 0, 1] + M[:, 1, 0]), M[:, 1, 1]))
        bad_pd = ~((a > 0.0) & (c > 0.0) & (a * c - b * b > 0.0))
    reasons = ((bad_finite, "is not finite (NaN or inf)"),
               (bad_sym, "is not symmetric"),
               (bad_pd, "is not positive definite"))
    first = len(pts)
    why = ""
    for mask, text in reasons:
        idx = np.flatnonzero(mask)
        if len(idx) and idx[0] < first:
            first, why = int(idx[0]), text
    if first < len(pts):
        x, y = pts[first]
        m = M[first]
        raise MetricError(f"metric at point {first} ({x:.6g}, {y:.6g}) {why}: "
                          f"[[{m[0, 0]:.6g}, {m[0, 1]:.6g}], [{m[1, 0]:.6g}, {m[1, 1]:.6g}]]",
                          point=(x, y))
    return M


#: directions of the compass search of :func:`check_vanishing` (the 8 grid neighbours)
_COMPASS = np.array([[1, 0], [-1, 0], [0, 1], [0, -1], [1, 1], [1, -1], [-1, 1], [-1, -1]], dtype=float)
#: start points of the search: the samples with the smallest sizes
SEARCH_STARTS = 8
#: a search ends once its step is this fraction of the size found (the minimum is resolved)
SEARCH_RESOLVED = 1e-3
#: and at the latest after this many steps (40 halvings of the start step and more)
SEARCH_STEPS = 200
#: a step moves only when it shrinks the size by more than this fraction: a size that
#: vanishes shrinks by about the step over the distance to its zero, at least
#: ``SEARCH_RESOLVED`` until the search ends, while along a nearly flat valley of a positive
#: minimum (the tanh front's finest size, almost constant along the front) every step found a
#: slightly smaller size, and each start ran all ``SEARCH_STEPS`` (0.09 s of its 1.6 s meshing)
SEARCH_GAIN = 1e-4


def _finest_size(M: np.ndarray) -> np.ndarray:
    """``1 / sqrt(lam_max)`` of SPD tensors ``(N, 2, 2)``: the smallest size they ask for."""
    a, b, c = M[:, 0, 0], 0.5 * (M[:, 0, 1] + M[:, 1, 0]), M[:, 1, 1]
    return 1.0 / np.sqrt(0.5 * (a + c) + np.hypot(0.5 * (a - c), b))


def check_vanishing(metric: Callable[[np.ndarray], np.ndarray], samples: ArrayLike,
                    bbox: Sequence[float], min_size: float, describe: Any = None) -> None:
    """Raise :class:`MetricError` when ``metric``'s smallest size falls below ``min_size``.

    Sampling alone misses a size that vanishes on a line between the samples (``abs(x - a)``
    is positive at every grid point), and then meshing asks for unbounded refinement there.
    So from the ``SEARCH_STARTS`` samples with the smallest sizes a compass search (8
    directions, step halved when no neighbour is smaller by a fraction ``SEARCH_GAIN``,
    inside ``bbox``) descends the smallest size until its step is ``SEARCH_RESOLVED`` times
    the size found (a positive minimum is then resolved: a vanishing one keeps shrinking
    with the step) or the size drops below ``min_size``.  Every point evaluated is checked
    by :func:`check_metric`, so a NaN or non-SPD value met on the way is reported too.
    ``describe``: the metric to name in the message (its ``describe()``, and its ``sizes``
    at the point when it has them).
    """
    pts = np.asarray(samples, dtype=float).reshape(-1, 2)
    x0, y0, x1, y1 = (float(v) for v in bbox)
    lo, hi = np.array([x0, y0]), np.array([x1, y1])
    h = _finest_size(check_metric(metric(pts), pts))
    starts = np.argsort(h, kind="stable")[:SEARCH_STARTS]
    x, hx = pts[starts].copy(), h[starts].copy()
    step = np.full(len(x), max(x1 - x0, y1 - y0) / np.sqrt(len(pts)))
    # a constant field has its one size at every sample: no search can find a smaller one
    for _ in range(0 if isinstance(metric, Constant) else SEARCH_STEPS):
        active = (step > SEARCH_RESOLVED * hx) & (hx >= min_size)
        if not active.any():
            break
        k = np.flatnonzero(active)
        cand = np.clip(x[k, None, :] + step[k, None, None] * _COMPASS[None], lo, hi).reshape(-1, 2)
        hc = _finest_size(check_metric(metric(cand), cand)).reshape(len(k), len(_COMPASS))
        best = np.argmin(hc, axis=1)
        better = hc[np.arange(len(k)), best] < hx[k] * (1.0 - SEARCH_GAIN)
        moved = k[better]
        x[moved] = cand.reshape(len(k), len(_COMPASS), 2)[better, best[better]]
        hx[moved] = hc[better, best[better]]
        step[k[~better]] *= 0.5
    worst = int(np.argmin(hx))
    if hx[worst] < min_size:
        px, py = x[worst]
        name = getattr(describe, "describe", None)
        what = f"the metric ({name()})" if callable(name) else "the metric"
        sizes = getattr(describe, "sizes", None)
        if callable(sizes):
            h1, h2, _ = sizes(x[worst:worst + 1])
            what += f", h1 = {h1[0]:.3g} and h2 = {h2[0]:.3g} there,"
        raise MetricError(f"{what} asks for size {hx[worst]:.3g} near ({px:.9g}, {py:.9g}), below "
                          f"{min_size:.3g}: its size vanishes there (zero along a line or at a point "
                          "between the samples); keep the sizes positive or clamp them with h_min",
                          point=(px, py))
