"""The verifier's own tensor arithmetic (metric distances, eigenvalues, square roots, tau).

Written again here on purpose, not imported from the engine (docs/design.md section 4.1): a
flaw in the engine's version must not hide from the verifier.
"""
from __future__ import annotations

from typing import Tuple

import numpy as np

#: relative tolerance of "nearest site" ties: w is closer than r when d_w < r (1 - TIE)
TIE = 1e-9


def d2(q: np.ndarray, w: np.ndarray, M: np.ndarray) -> np.ndarray:
    """(q - w)^T M (q - w), batched over leading axes (broadcast as numpy does).

    Written out term by term: numpy's einsum over broadcast axes is several times slower, and
    this is the verifier's innermost evaluation (the encroachment test calls it millions of
    times on large meshes)."""
    d = q - w
    d0, d1 = d[..., 0], d[..., 1]
    return d0 * (M[..., 0, 0] * d0 + M[..., 0, 1] * d1) + d1 * (M[..., 1, 0] * d0 + M[..., 1, 1] * d1)


def smallest_eigenvalue(M: np.ndarray) -> np.ndarray:
    """Smallest eigenvalue of symmetric 2x2 tensors (..., 2, 2)."""
    a, b, c = M[..., 0, 0], M[..., 0, 1], M[..., 1, 1]
    return 0.5 * (a + c) - np.sqrt(0.25 * (a - c) ** 2 + b * b)


def sqrt_spd(M: np.ndarray) -> np.ndarray:
    """Symmetric square root F (F^T F = M) of SPD 2x2 tensors."""
    w, U = np.linalg.eigh(M)
    return np.einsum("...ik,...k,...jk->...ij", U, np.sqrt(w), U)


def generalised_eigenvalues(Ma: np.ndarray, Mb: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Smallest and largest ``lam`` with ``M_b v = lam M_a v`` for SPD tensor pairs.

    They solve ``det(M_a) lam^2 - tr(adj(M_a) M_b) lam + det(M_b) = 0``; ``lam_min`` is
    ``v^T M_b v / v^T M_a v`` minimised over v, so ``M_b >= lam_min M_a`` (Loewner order).
    """
    da = Ma[..., 0, 0] * Ma[..., 1, 1] - Ma[..., 0, 1] ** 2
    db = Mb[..., 0, 0] * Mb[..., 1, 1] - Mb[..., 0, 1] ** 2
    tr = Ma[..., 1, 1] * Mb[..., 0, 0] + Ma[..., 0, 0] * Mb[..., 1, 1] - 2 * Ma[..., 0, 1] * Mb[..., 0, 1]
    disc = np.sqrt(np.maximum(tr * tr - 4 * da * db, 0.0))
    hi = (tr + disc) / (2 * da)
    return db / (da * hi), hi


def tau(Ma: np.ndarray, Mb: np.ndarray) -> np.ndarray:
    """Relative distortion max(||F_b F_a^-1||, ||F_a F_b^-1||) of tensor pairs.

    ``||F_b F_a^-1||_2^2`` is the largest generalised eigenvalue of ``M_b v = lam M_a v``, the
    other norm squared one over the smallest.
    """
    lo, hi = generalised_eigenvalues(Ma, Mb)
    return np.sqrt(np.maximum(hi, 1.0 / lo))
