"""Closed-form, vectorised algebra of 2x2 symmetric positive definite metric tensors.

Every function works on stacks: an ``(N, 2, 2)`` array (a single ``(2, 2)`` tensor is
accepted and the result keeps its shape).  Internally a symmetric tensor is handled as its
three components ``(a, b, c)`` = ``[[a, b], [b, c]]``; the ``*_abc`` functions work on those
component arrays (any common shape) and are what the hot loops (gradation sweeps) call, since
they avoid building ``(N, 2, 2)`` temporaries.

Conventions: a metric ``M`` measures length as ``|v|_M = sqrt(v^T M v)``; the size along a
unit direction ``u`` is ``1 / |u|_M``.  ``sizes_to_tensor(h1, h2, angle)`` is
``R(angle) diag(1/h1^2, 1/h2^2) R(angle)^T`` (angle in radians, h1 along the direction at
``angle``).  Spectral functions use the decomposition
``S = m I + r K`` with ``m`` the mean eigenvalue, ``r >= 0`` the half gap and ``K`` a unit
reflection ``[[cos p, sin p], [sin p, -cos p]]``; then ``f(S) = (f(m+r)+f(m-r))/2 I +
(f(m+r)-f(m-r))/2 K``, which stays exact when the eigenvalues coincide (no division by a gap).
"""
from __future__ import annotations

from typing import Callable, Tuple

import numpy as np
from numpy.typing import ArrayLike

Abc = Tuple[np.ndarray, np.ndarray, np.ndarray]


# ----------------------------------------------------------------------------- components
def split(M: ArrayLike) -> Abc:
    """Components ``(a, b, c)`` of symmetric tensors (the off-diagonal is averaged)."""
    M = np.asarray(M, dtype=float)
    return M[..., 0, 0], 0.5 * (M[..., 0, 1] + M[..., 1, 0]), M[..., 1, 1]


def join(a: ArrayLike, b: ArrayLike, c: ArrayLike) -> np.ndarray:
    """Stack components back into tensors of shape ``shape + (2, 2)``."""
    a, b, c = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float), np.asarray(c, float))
    out = np.empty(a.shape + (2, 2))
    out[..., 0, 0] = a
    out[..., 0, 1] = b
    out[..., 1, 0] = b
    out[..., 1, 1] = c
    return out


def _eigenvalues_abc(a: np.ndarray, b: np.ndarray, c: np.ndarray):
    """``(lam_max, lam_min, m, h, r)``: the eigenvalues, the mean ``m``, the half difference
    ``h = (a - c) / 2`` of the diagonal and the half gap ``r = hypot(h, b)``.

    For positive definite input ``lam_min`` is taken as ``det / lam_max`` so that it keeps
    full relative precision even for extreme anisotropy (where ``m - r`` would cancel).
    """
    m = 0.5 * (a + c)
    h = 0.5 * (a - c)
    r = np.hypot(h, b)
    lam_max = m + r
    det = a * c - b * b
    pd = (det > 0.0) & (m > 0.0)
    lam_min = np.where(pd, det / np.where(pd, lam_max, 1.0), m - r)
    return lam_max, lam_min, m, h, r


def eig_abc(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigenvalues ``(lam_max, lam_min)`` and the angle (radians) of the lam_max eigenvector
    (``lam_min`` as in :func:`_eigenvalues_abc`)."""
    lam_max, lam_min, _, _, _ = _eigenvalues_abc(a, b, c)
    theta = 0.5 * np.arctan2(2.0 * b, a - c)
    return lam_max, lam_min, theta


def spectral_abc(a: np.ndarray, b: np.ndarray, c: np.ndarray,
                 f: Callable[[np.ndarray], np.ndarray]) -> Abc:
    """``f(S)`` for symmetric ``S = [[a, b], [b, c]]``, ``f`` applied to the eigenvalues.

    ``K = (S - m I) / r`` gives ``cos p = h / r`` and ``sin p = b / r`` without trigonometry
    (any unit reflection serves when ``r = 0``: both eigenvalues are then the same).
    """
    lam_max, lam_min, _, h, r = _eigenvalues_abc(a, b, c)
    return _spectral_from(lam_max, lam_min, h, r, b, f)


def _spectral_from(lam_max, lam_min, h, r, b, f) -> Abc:
    """:func:`spectral_abc` from the parts :func:`_eigenvalues_abc` returned (``b`` the
    tensors' off-diagonal component)."""
    f1, f2 = f(lam_max), f(lam_min)
    mean, half = 0.5 * (f1 + f2), 0.5 * (f1 - f2)
    split_ = r > 0.0
    safe = np.where(split_, r, 1.0)
    cp = np.where(split_, h / safe, 1.0)
    sp = np.where(split_, b / safe, 0.0)
    return mean + half * cp, half * sp, mean - half * cp


def sqrt_abc(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> Abc:
    """Symmetric square root of SPD tensors: ``(S + sqrt(det) I) / sqrt(tr + 2 sqrt(det))``."""
    s = np.sqrt(a * c - b * b)
    t = np.sqrt(a + c + 2.0 * s)
    return (a + s) / t, b / t, (c + s) / t


def intersect_abc(a1: np.ndarray, b1: np.ndarray, c1: np.ndarray,
                  a2: np.ndarray, b2: np.ndarray, c2: np.ndarray,
                  return_gain: bool = False):
    """Metric intersection by simultaneous reduction (see :func:`intersect_tensors`).

    With ``F = sqrt(A)`` and ``C = F^-1 B F^-1``, the result is ``F max(I, C) F`` where the
    maximum is spectral.  With ``return_gain`` the largest eigenvalue of ``C`` is returned
    too: the result differs from ``A`` exactly when it exceeds 1.
    """
    fa, fb, fc = sqrt_abc(a1, b1, c1)
    det_f = fa * fc - fb * fb
    ia, ib, ic = fc / det_f, -fb / det_f, fa / det_f  # F^-1 (symmetric)
    # C = F^-1 B F^-1
    ta, tb = ia * a2 + ib * b2, ia * b2 + ib * c2      # first row of F^-1 B
    tc, td = ib * a2 + ic * b2, ib * b2 + ic * c2      # second row
    ca, cb, cc = ta * ia + tb * ib, ta * ib + tb * ic, tc * ib + td * ic
    lam_max, lam_min, _, h, r = _eigenvalues_abc(ca, cb, cc)   # once: the gain is lam_max
    ga, gb, gc = _spectral_from(lam_max, lam_min, h, r, cb, lambda lam: np.maximum(lam, 1.0))
    # R = F G F
    ua, ub = fa * ga + fb * gb, fa * gb + fb * gc
    uc, ud = fb * ga + fc * gb, fb * gb + fc * gc
    ra, rb, rc = ua * fa + ub * fb, ua * fb + ub * fc, uc * fb + ud * fc
    if return_gain:
        return (ra, rb, rc), lam_max
    return ra, rb, rc


# ----------------------------------------------------------------------------- public API
def _as_stack(M: ArrayLike) -> np.ndarray:
    M = np.asarray(M, dtype=float)
    if M.shape[-2:] != (2, 2):
        raise ValueError(f"metric tensors must have shape (N, 2, 2), got {M.shape}")
    return M


def sizes_to_tensor(h1: ArrayLike, h2: ArrayLike, angle: ArrayLike = 0.0) -> np.ndarray:
    """Tensors ``R(angle) diag(1/h1^2, 1/h2^2) R(angle)^T``, shape ``broadcast + (2, 2)``.

    ``h1`` is the size (length units) along the direction at ``angle`` (radians, CCW from +x),
    ``h2`` the size across it.  Scalars broadcast; for (N,) inputs the result is (N, 2, 2).
    """
    h1, h2, angle = np.broadcast_arrays(np.asarray(h1, float), np.asarray(h2, float),
                                        np.asarray(angle, float))
    l1, l2 = 1.0 / (h1 * h1), 1.0 / (h2 * h2)
    co, si = np.cos(angle), np.sin(angle)
    return join(l1 * co * co + l2 * si * si, (l1 - l2) * co * si, l1 * si * si + l2 * co * co)


def tensor_to_sizes(M: ArrayLike) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`sizes_to_tensor`: ``(h1, h2, angle)`` with ``h1 >= h2``.

    ``h1`` is the largest size, ``angle`` in ``(-pi/2, pi/2]`` its direction, ``h2`` the
    size across; ``sizes_to_tensor(*tensor_to_sizes(M))`` reproduces ``M``.
    """
    lam_max, lam_min, theta = eig_abc(*split(_as_stack(M)))
    angle = theta + 0.5 * np.pi  # direction of lam_min, i.e. of the largest size
    angle = np.where(angle > 0.5 * np.pi, angle - np.pi, angle)
    return 1.0 / np.sqrt(lam_min), 1.0 / np.sqrt(lam_max), angle


def deformation(M: ArrayLike) -> np.ndarray:
    """Deformation tensors ``F`` with ``F^T F = M`` and ``det F > 0``: the symmetric root."""
    return join(*sqrt_abc(*split(_as_stack(M))))


def eig_bounds(M: ArrayLike) -> Tuple[np.ndarray, np.ndarray]:
    """Smallest and largest eigenvalue of each tensor: ``(lam_min, lam_max)``.

    Sizes follow as ``h_max = 1/sqrt(lam_min)`` and ``h_min = 1/sqrt(lam_max)``.
    """
    lam_max, lam_min, _ = eig_abc(*split(_as_stack(M)))
    return lam_min, lam_max


def intersect_tensors(A: ArrayLike, B: ArrayLike) -> np.ndarray:
    """Intersection of metrics: the largest ellipse inside both unit ellipses.

    Simultaneous reduction: in the basis that diagonalises ``A`` and ``B`` together, take the
    larger eigenvalue of each (the smaller size wins in every direction).  The result ``R``
    satisfies ``R >= A`` and ``R >= B`` (as quadratic forms) and equals ``A`` when
    ``A >= B``.  Symmetric in its arguments up to rounding.
    """
    A, B = np.broadcast_arrays(_as_stack(A), _as_stack(B))
    return join(*intersect_abc(*split(A), *split(B)))


def log_tensor(M: ArrayLike) -> np.ndarray:
    """Matrix logarithm of SPD tensors (symmetric result), closed form."""
    return join(*spectral_abc(*split(_as_stack(M)), np.log))


def exp_tensor(L: ArrayLike) -> np.ndarray:
    """Matrix exponential of symmetric tensors (SPD result), closed form."""
    return join(*spectral_abc(*split(_as_stack(L)), np.exp))
