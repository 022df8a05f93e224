"""The elementwise algebra of the gradation sweeps (``metric.gradation``), written once.

Every function takes tensor components (``a, b, c`` of ``[[a, b], [b, c]]``) as numbers or as
arrays of one shape and uses only ``+ - * /``, ``sqrt``, ``maximum`` and ``minimum``, in a
fixed order: numpy applies it to whole grid lines (``gradation._intersect_where``), and the
compiled sweep (``metric.sweep_compiled``, numba) to one node at a time, with the same
floating-point result.  In-place operators are applied only to fresh temporaries (on numbers
they rebind), so the inputs are never changed.

The metric ``grow(S, v) = S / (1 + ln(beta) |v|_S)^2`` (see ``metric.gradation``) is ``S``
divided by a *growth divisor*; the intersection of a target ``T`` with a grown ``G`` comes
from the pencil ``det(G - mu T) = det(T) mu^2 - e mu + det(G) = 0``.
"""
from __future__ import annotations

import numpy as np

#: keeps ``0 / 0`` out of :func:`intersection_weights` (gap and numerator both zero: ``G = mu T``)
TINY = 1e-300


def straight_divisor(s_across, length):
    """``(1 + ln(beta) |v|_S)^2`` for ``v`` across the lines: ``s_across`` is the source's
    component along ``v`` (``S_xx`` or ``S_yy``), ``length`` the signed ``ln(beta) |v|``."""
    d = np.sqrt(s_across) * abs(length)
    d += 1.0
    return d * d


def diagonal_divisor(s_across, s_b, s_other, length, along_sq, along_2):
    """As :func:`straight_divisor` for a diagonal ``v``: ``length`` its part across the lines,
    ``along_sq`` and ``along_2`` the square and twice its part along them (all scaled by
    ``ln beta``); ``s_b`` the off-diagonal component, ``s_other`` the one along the lines."""
    d = s_across * (length * length)
    d += s_b * (along_2 * length)
    d += s_other * along_sq
    d = np.sqrt(d)
    d += 1.0
    return d * d


#: relative margin by which a screen through :func:`pencil` keeps what comes below its
#: threshold, before an exact test (``turning._bound_pass``, ``hold._coarser_at_centres``):
#: far above the rounding by which two ways of computing a gain differ
SCREEN_MARGIN = 1e-6


def pencil(a1, b1, c1, a2, b2, c2):
    """The larger generalised eigenvalue ``mu+`` of ``G = (a2, b2, c2)`` against ``T = (a1,
    b1, c1)`` (the largest factor by which ``G`` exceeds ``T`` in squared length), with
    ``det G`` and ``2 det(T) mu+`` for :func:`intersection_weights`."""
    det_t = a1 * c1
    det_t -= b1 * b1
    det_g = a2 * c2
    det_g -= b2 * b2
    e = a1 * c2
    e += c1 * a2
    e -= 2.0 * b1 * b2
    root = e * e
    root -= 4.0 * det_t * det_g
    root = np.sqrt(np.maximum(root, 0.0))
    root += e                                  # 2 det_t mu+
    return root / (2.0 * det_t), det_g, root


def intersection_weights(mu_p, det_g, root):
    """The simultaneous-reduction intersection of ``T`` and ``G`` is ``c_g G + c_t T``; returns
    ``(c_g, c_t)`` from :func:`pencil`'s output, without eigenvectors.  With the rank-one
    projectors ``P+ = (G - mu- T) / (mu+ - mu-)``, ``P- = (mu+ T - G) / (mu+ - mu-)`` (``T =
    P+ + P-``, ``G = mu+ P+ + mu- P-``) the intersection is ``max(1, mu+) P+ + max(1, mu-) P-``.
    Used where ``mu+ > 1 + CHANGE_RTOL``: the gap ``mu+ - mu-`` is then either at least
    ``CHANGE_RTOL`` or both exceed 1 (the result is ``G``, also when ``G`` is a multiple of
    ``T``: the ``TINY`` terms make that ``1 * G``)."""
    mu_m = 2.0 * det_g / root                  # mu+ mu- = det_g / det_t
    low = np.maximum(mu_m, 1.0)
    gap = mu_p - mu_m
    gap += TINY
    c_g = mu_p - low
    c_g += TINY
    c_g /= gap
    c_t = low - mu_m
    c_t *= mu_p
    c_t /= gap
    return c_g, c_t


def exceeds(a1, b1, c1, a2, b2, c2, factor):
    """Whether ``G > factor * T`` in some direction: ``D = factor T - G`` is not positive
    semidefinite (a diagonal entry or ``det D`` negative); fewer operations than
    :func:`pencil`."""
    da = a1 * factor
    da -= a2
    dc = c1 * factor
    dc -= c2
    db = b1 * factor
    db -= b2
    return (np.minimum(da, dc) < 0.0) | (da * dc < db * db)
