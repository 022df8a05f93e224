"""Validation of metric values: every tensor must be finite, symmetric and positive definite."""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..errors import MetricError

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
    with np.errstate(invalid="ignore"):
        bad_sym = np.abs(M[:, 0, 1] - M[:, 1, 0]) > SYMMETRY_RTOL * scale
        a, b, c = M[:, 0, 0], 0.5 * (M[:, 0, 1] + M[:, 1, 0]), M[:, 1, 1]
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
