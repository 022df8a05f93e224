"""The engine's one encroachment predicate: does a site own part of a curve edge?

A curve edge e = (a, b), the piece c of its curve between the parameters ta < tb of its end
sites, is **encroached** by a site w (at ``pw``, tensor ``Mw``; w not an end of e) when, for
some point z of c,

    h(z) = d_w(z)^2 - KAPPA * min(d_a(z)^2, d_b(z)^2) < 0,       KAPPA = 1 - TIE,

each distance in its own site's metric (docs/design.md section 1.7).  That is the one tie
rule: w must be closer than both ends by a relative ``TIE`` (1e-9) of the squared distance,
for a site already in the triangulation and for a point about to be inserted alike.  The
verifier's own test (``verify/encroachment.py``, ``d_w < (1 - 1e-9) d``) flags a subset of
what this predicate flags, so every edge the engine leaves passes it.

How ``min_z h(z) < 0`` is decided:

- **segments and elliptical (so circular) arcs: exactly.**  ``q_x = d_w^2 - KAPPA d_x^2``
  (x in {a, b}) is a quadratic in the segment's parameter and a trigonometric polynomial of
  degree 2 in the angle of an arc.  ``max(q_a, q_b)`` attains its least value at an end of
  the edge (where it is positive: an end owns itself), at a stationary point of ``q_a`` or
  ``q_b``, or where ``q_a = q_b``, i.e. ``d_a = d_b``.  Those points are closed-form roots on
  a segment and the roots of quartics in ``tan(phi / 2)`` on an arc (companion eigenvalues;
  the real part of every root is tried, so no real root is lost to rounding); ``h`` is then
  evaluated on the exact curve at each of them.  A minimisation, not a sign count: an error
  in a root moves the value found by a second-order amount only.
- **other curves** (Bezier, B-splines, joined or FreeCAD curves): adaptive and certified up
  to a stated bound.  ``g = d_w - sqrt(KAPPA) min(d_a, d_b)`` is Lipschitz along the curve
  with constant ``L S``: ``L = sqrt(lmax(M_w)) + max(sqrt(lmax(M_a)), sqrt(lmax(M_b)))`` and
  S the curve's speed, taken as ``SPEED_MARGIN`` times the largest of ``GENERIC_INTERVALS +
  1`` sampled speeds on the edge.  Each interval whose lower bound ``(g_i + g_j - L S dt) /
  2`` is negative is bisected, down to ``GENERIC_DEPTH`` levels; a sample with ``g < 0`` is
  an encroachment.  A site passed thus is nowhere on the edge closer than
  ``sqrt(KAPPA) min(d_a, d_b) - L S dt_min / 2`` metric units, ``dt_min = (tb - ta) /
  (GENERIC_INTERVALS 2^GENERIC_DEPTH)``, provided the speed bound holds.

A cheap sound filter comes first: a site whose least possible distance to a disk holding the
edge exceeds the largest possible distance of the nearer end cannot encroach.
"""
from __future__ import annotations

import math
from typing import Tuple

import numpy as np

from ..geometry.curves import EllipticalArc, Segment
from ..metric.curvature import curvature_of
from .criteria import TIE
from .predicates import dist2

#: a site encroaches where its squared distance is below KAPPA times that of both ends
KAPPA = 1.0 - TIE
#: first uniform intervals per edge of the certified test on curves without an exact test
GENERIC_INTERVALS = 16
#: bisection levels of that test (the bound of the module docstring)
GENERIC_DEPTH = 12
#: the speed bound of that test, relative to the largest sampled speed on the edge (and the
#: curvature bound of :func:`curvature_bound`, relative to the largest sampled curvature)
SPEED_MARGIN = 1.5
#: sampled curvatures per edge of :func:`curvature_bound`
CURVATURE_SAMPLES = 4 * GENERIC_INTERVALS + 1


def exact(curve) -> bool:
    """Is the test exact on ``curve`` (a segment or an elliptical arc)?"""
    return isinstance(curve, (Segment, EllipticalArc))


def encroached(curve, ta: np.ndarray, tb: np.ndarray, pa: np.ndarray, Ma: np.ndarray, pb: np.ndarray,
               Mb: np.ndarray, pw: np.ndarray, Mw: np.ndarray) -> np.ndarray:
    """(k,) bool: does site k (``pw[k]``, ``Mw[k]``) encroach the edge of ``curve`` between
    the parameters ``ta[k] < tb[k]`` whose ends are at ``pa[k]``, ``pb[k]`` with tensors
    ``Ma[k]``, ``Mb[k]``?  The predicate of the module docstring; one curve per call, every
    argument an array over the k pairs."""
    ta, tb = np.asarray(ta, dtype=float), np.asarray(tb, dtype=float)
    S, MS = np.stack([pw, pa, pb]), np.stack([Mw, Ma, Mb])          # sites w, a, b: (3, k, 2)
    near = np.flatnonzero(_may_encroach(curve, ta, tb, S, MS))
    out = np.zeros(len(ta), dtype=bool)
    if not len(near):
        return out
    args = (curve, ta[near], tb[near], S[:, near], MS[:, near])
    out[near] = worst_point(*args)[1] < 0.0 if exact(curve) else _generic_encroached(*args)
    return out


def worst_point(curve, ta: np.ndarray, tb: np.ndarray, S: np.ndarray, MS: np.ndarray
                ) -> Tuple[np.ndarray, np.ndarray]:
    """For a segment or an elliptical arc: per pair, the parameter t among the candidates of
    the module docstring where the scale-free excess ``h / d_w^2`` is least, and that excess
    (< 0: encroached).  ``S`` (3, k, 2) and ``MS`` (3, k, 2, 2) are the sites w, a, b."""
    t = (_segment_candidates if isinstance(curve, Segment) else _arc_candidates)(curve, ta, tb, S, MS)
    z = np.asarray(curve.point(t.ravel()), dtype=float).reshape(t.shape + (2,))
    d = dist2(z[None], S[:, :, None], MS[:, :, None])                   # (3, k, m)
    h = (d[0] - KAPPA * np.minimum(d[1], d[2])) / np.maximum(d[0], 1e-300)
    j = np.argmin(h, axis=1)
    rows = np.arange(len(t))
    return t[rows, j], h[rows, j]


def _abc(M: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The entries (a, b, c) of symmetric tensors [[a, b], [b, c]]."""
    return M[..., 0, 0], 0.5 * (M[..., 0, 1] + M[..., 1, 0]), M[..., 1, 1]


def root_eigenvalues(M: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """sqrt of the largest and of the smallest eigenvalue of each tensor (0 if rounding
    makes it negative): the Lipschitz constants of its distance, above and below."""
    a, b, c = _abc(M)
    mean, radius = 0.5 * (a + c), np.hypot(0.5 * (a - c), b)
    return np.sqrt(mean + radius), np.sqrt(np.maximum(mean - radius, 0.0))


def speed_bound(curve, ta: np.ndarray, tb: np.ndarray) -> np.ndarray:
    """An upper bound of |c'| on each edge: exact for segments and elliptical arcs, else
    ``SPEED_MARGIN`` times the largest of ``GENERIC_INTERVALS + 1`` sampled speeds."""
    if isinstance(curve, Segment):
        return np.full(len(ta), float(np.hypot(*(curve.p1 - curve.p0))))
    if isinstance(curve, EllipticalArc):
        return np.full(len(ta), max(curve.a, curve.b))
    t = ta[:, None] + (tb - ta)[:, None] * np.linspace(0.0, 1.0, GENERIC_INTERVALS + 1)
    g = np.asarray(curve.derivative(t.ravel()), dtype=float).reshape(t.shape + (2,))
    return SPEED_MARGIN * np.hypot(g[..., 0], g[..., 1]).max(axis=1)


def curvature_bound(curve, ta: np.ndarray, tb: np.ndarray) -> np.ndarray:
    """An upper bound of the curvature (1/length) on each edge: 0 on segments, the ellipse's
    largest ``max(a, b) / min(a, b)^2`` on elliptical arcs, else ``SPEED_MARGIN`` times the
    largest of ``CURVATURE_SAMPLES`` sampled curvatures (the same standard as
    :func:`speed_bound`)."""
    if isinstance(curve, Segment):
        return np.zeros(len(ta))
    if isinstance(curve, EllipticalArc):
        return np.full(len(ta), max(curve.a, curve.b) / min(curve.a, curve.b) ** 2)
    t = ta[:, None] + (tb - ta)[:, None] * np.linspace(0.0, 1.0, CURVATURE_SAMPLES)
    return SPEED_MARGIN * curvature_of(curve, t.ravel()).reshape(t.shape).max(axis=1)


def _may_encroach(curve, ta: np.ndarray, tb: np.ndarray, S: np.ndarray, MS: np.ndarray) -> np.ndarray:
    """(k,) bool, False only where w cannot encroach: the edge lies in the disk of radius
    ``rho`` (half its arc length bound) about its middle point m, w is at least
    ``sqrt(lmin(M_w)) (|w - m| - rho)`` from every point of it and an end e at most
    ``sqrt(lmax(M_e)) (|e - m| + rho)``."""
    m = np.asarray(curve.point(0.5 * (ta + tb)), dtype=float).reshape(-1, 2)
    rho = 0.5 * speed_bound(curve, ta, tb) * (tb - ta) * (1 + 1e-9)
    dist = np.hypot(S[..., 0] - m[:, 0], S[..., 1] - m[:, 1])             # (3, k)
    big, small = root_eigenvalues(MS)
    low = small[0] * np.maximum(dist[0] - rho, 0.0)
    high = np.minimum(big[1] * (dist[1] + rho), big[2] * (dist[2] + rho))
    return low < high * (1 + 1e-9)


# ------------------------------------------------------------------ segments
def _segment_candidates(curve, ta: np.ndarray, tb: np.ndarray, S: np.ndarray, MS: np.ndarray) -> np.ndarray:
    """(k, 5) parameters: the stationary points of q_a and q_b, the points d_a = d_b, the
    middle (NaN-free, clipped to the edge)."""
    z = np.asarray(curve.point(np.concatenate([ta, tb])), dtype=float).reshape(2, -1, 2)
    z0, D = z[0], z[1] - z[0]
    # d_x^2(z0 + u D) = A u^2 + 2 B u + C for x = w, a, b
    a, b, c = _abc(MS)
    MD0, MD1 = a * D[:, 0] + b * D[:, 1], b * D[:, 0] + c * D[:, 1]
    g = z0 - S
    A, B, C = D[:, 0] * MD0 + D[:, 1] * MD1, g[..., 0] * MD0 + g[..., 1] * MD1, dist2(g, 0.0, MS)
    alpha, beta = A[0] - KAPPA * A[1:], B[0] - KAPPA * B[1:]
    with np.errstate(divide="ignore", invalid="ignore"):
        stationary = np.where(alpha > 0, -beta / alpha, np.nan)          # (2, k)
        # d_a = d_b: (A_a - A_b) u^2 + 2 (B_a - B_b) u + (C_a - C_b) = 0, cancellation-free
        qa, qb, qc = A[1] - A[2], B[1] - B[2], C[1] - C[2]
        disc = qb * qb - qa * qc
        s = -(qb + np.copysign(np.sqrt(np.maximum(disc, 0.0)), qb))
        cross = np.where(disc >= 0, np.stack([s / qa, qc / s]), np.nan)
    u = np.vstack([stationary, cross, np.full((1, len(ta)), 0.5)]).T
    u = np.clip(np.where(np.isfinite(u), u, 0.5), 0.0, 1.0)
    return ta[:, None] + u * (tb - ta)[:, None]


# ------------------------------------------------------------------ elliptical arcs
def _trig(curve, tm: np.ndarray, S: np.ndarray, MS: np.ndarray) -> np.ndarray:
    """``d_x^2`` at ``t = tm + phi`` for the sites x of ``S`` (3, k, 2) as ``c0 + c1 cos phi
    + s1 sin phi + c2 cos 2phi + s2 sin 2phi``: (3, k, 5) coefficients (c0, c1, s1, c2, s2)."""
    cr, sr = math.cos(curve.rotation), math.sin(curve.rotation)
    ax, bx = curve.a * np.array([cr, sr]), curve.b * np.array([-sr, cr])
    U = np.cos(tm)[:, None] * ax + np.sin(tm)[:, None] * bx       # z = centre + cos(phi) U + sin(phi) V
    V = np.cos(tm)[:, None] * bx - np.sin(tm)[:, None] * ax
    a, b, c = _abc(MS)
    MU0, MU1 = a * U[:, 0] + b * U[:, 1], b * U[:, 0] + c * U[:, 1]
    MV0, MV1 = a * V[:, 0] + b * V[:, 1], b * V[:, 0] + c * V[:, 1]
    uu, vv, uv = U[:, 0] * MU0 + U[:, 1] * MU1, V[:, 0] * MV0 + V[:, 1] * MV1, V[:, 0] * MU0 + V[:, 1] * MU1
    g = curve.center - S
    return np.stack([dist2(g, 0.0, MS) + 0.5 * (uu + vv), 2.0 * (g[..., 0] * MU0 + g[..., 1] * MU1),
                     2.0 * (g[..., 0] * MV0 + g[..., 1] * MV1), 0.5 * (uu - vv), uv], axis=-1)


def _derivative(f: np.ndarray) -> np.ndarray:
    """The trigonometric coefficients of d/dphi of ``f`` (last axis as :func:`_trig`)."""
    c1, s1, c2, s2 = f[..., 1], f[..., 2], f[..., 3], f[..., 4]
    return np.stack([np.zeros_like(c1), s1, -c1, 2.0 * s2, -2.0 * c2], axis=-1)


def _half_angle_roots(f: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(..., 4) real parts of the roots y of ``(1 + x^2)^2 f(phi)``, ``x = tan(phi / 2) =
    X y``, a quartic in y (companion eigenvalues).  A vanishing leading coefficient is raised
    to 1e-13 of the largest, which sends the lost roots far outside |y| <= 1."""
    c0, c1, s1, c2, s2 = (f[..., i] for i in range(5))
    p = np.stack([c0 - c1 + c2, 2 * s1 - 4 * s2, 2 * c0 - 6 * c2, 2 * s1 + 4 * s2, c0 + c1 + c2], axis=-1)
    p = p * X[:, None] ** np.arange(4, -1, -1)
    p = p / np.maximum(np.abs(p).max(axis=-1, keepdims=True), 1e-300)
    lead = p[..., 0]
    p[..., 0] = np.where(np.abs(lead) < 1e-13, np.where(lead < 0, -1e-13, 1e-13), lead)
    C = np.zeros(p.shape[:-1] + (4, 4))
    C[..., 0, :] = -p[..., 1:] / p[..., :1]
    C[..., [1, 2, 3], [0, 1, 2]] = 1.0
    return np.linalg.eigvals(C).real


def _arc_candidates(curve, ta: np.ndarray, tb: np.ndarray, S: np.ndarray, MS: np.ndarray) -> np.ndarray:
    """(k, 13) parameters: the real parts of the roots of (q_a)', (q_b)' and d_a^2 - d_b^2
    inside the edge (others replaced by the middle), and the middle."""
    tm, X = 0.5 * (ta + tb), np.tan(0.25 * (tb - ta))
    f = _trig(curve, tm, S, MS)
    polys = np.stack([_derivative(f[0] - KAPPA * f[1]), _derivative(f[0] - KAPPA * f[2]), f[1] - f[2]])
    y = _half_angle_roots(polys, X)                                      # (3, k, 4)
    y = np.concatenate([y[0], y[1], y[2], np.zeros((len(ta), 1))], axis=1)
    y = np.where(np.isfinite(y) & (np.abs(y) <= 1.0), y, 0.0)
    return tm[:, None] + 2.0 * np.arctan(y * X[:, None])


# ------------------------------------------------------------------ other curves
def _generic_encroached(curve, ta: np.ndarray, tb: np.ndarray, S: np.ndarray, MS: np.ndarray) -> np.ndarray:
    """The certified adaptive test of the module docstring, vectorised over pairs."""
    k = len(ta)
    big = root_eigenvalues(MS)[0]
    L = (big[0] + np.maximum(big[1], big[2])) * speed_bound(curve, ta, tb)
    root_kappa = math.sqrt(KAPPA)

    def gap(rows: np.ndarray, t: np.ndarray) -> np.ndarray:
        z = np.asarray(curve.point(t), dtype=float).reshape(-1, 2)
        d = dist2(z, S[:, rows], MS[:, rows])
        return np.sqrt(d[0]) - root_kappa * np.sqrt(np.minimum(d[1], d[2]))

    t = ta[:, None] + (tb - ta)[:, None] * np.linspace(0.0, 1.0, GENERIC_INTERVALS + 1)
    g = gap(np.repeat(np.arange(k), GENERIC_INTERVALS + 1), t.ravel()).reshape(k, -1)
    out = (g < 0.0).any(axis=1)
    # open intervals: pair, left parameter, width, g at the left and at the right end
    pair = np.repeat(np.arange(k), GENERIC_INTERVALS)
    left, width = t[:, :-1].ravel(), np.repeat((tb - ta) / GENERIC_INTERVALS, GENERIC_INTERVALS)
    gl, gr = g[:, :-1].ravel(), g[:, 1:].ravel()
    for _ in range(GENERIC_DEPTH):
        keep = ~out[pair] & (gl + gr < L[pair] * width)
        pair, left, width, gl, gr = pair[keep], left[keep], 0.5 * width[keep], gl[keep], gr[keep]
        if not len(pair):
            break
        gm = gap(pair, left + width)
        out[pair[gm < 0.0]] = True
        pair, left, width = np.r_[pair, pair], np.r_[left, left + width], np.r_[width, width]
        gl, gr = np.r_[gl, gm], np.r_[gm, gr]
    return out
