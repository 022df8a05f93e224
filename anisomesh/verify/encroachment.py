"""``curves.encroached``: no site other than its two ends owns a point of a curve edge
(docs/design.md sections 1.7 and 4.2).

A curve edge (a, b), the piece c of its curve between the nodes a and b, is encroached by a
site w when some point z of c is closer to w, in w's metric, than to both a and b, each in its
own metric (with the tie rule ``d_w < (1 - TIE) d``): then Vor(a) and Vor(b) do not cover c.
The test is the verifier's own and does not sample the engine's points:

- candidates: every site w that could be closer than ``R`` somewhere on c, where c lies in a
  convex hull of four points (:func:`_hulls`) and ``R`` bounds ``min(d_a, d_b)`` on it
  (:meth:`~.sites.SiteIndex.near_hull`; sound, no site is missed);
- segments and elliptical (so circular) arcs, exact: ``q_e(t) = d_w^2 - (1 - TIE)^2 d_e^2``,
  e in {a, b}, is a quadratic in the segment's parameter, and for an arc a trigonometric
  polynomial of degree 2 in the angle, a quartic in ``tan(phi / 2)``.  Between consecutive
  real roots of q_a and q_b neither changes sign, so testing one point of each interval (its
  middle) decides exactly whether ``max(q_a, q_b) < 0`` anywhere on c;
- other curves (Bezier, B-splines, wrapped or FreeCAD curves): ``GENERIC_SAMPLES`` points per
  edge (the engine uses 15), evaluated once per edge, then a golden-section refinement of
  ``max(q_a, q_b)`` around the best sample.  A sampled claim still, but denser than and
  independent of the engine's.  Their hull is a box along the chord from the same samples,
  widened by a sampled curvature bound: as thin as the piece is straight, so a thin boundary
  layer's B-spline edge has few candidates (campaign seed 9, 26k triangles at 114:1: 36
  thousand (edge, site) pairs instead of 1.85 million with a square hull; ``verify`` 2.6 s
  of CPU instead of 66 s, the same verdict and margin).
"""
from __future__ import annotations

import math
from typing import Tuple

import numpy as np

from ..geometry.curves import EllipticalArc, Segment
from .report import Report, ids_tuple
from .sites import SiteIndex
from .tensors import TIE, d2
from .topology import Topology

#: uniform split points per edge added to the roots (harmless extra tests of the exact path)
EXACT_GUARD_SAMPLES = 16
#: sample points per curve edge on curves without an exact test
GENERIC_SAMPLES = 64
#: golden-section steps of the refinement on those curves
REFINE_STEPS = 40
#: (edge, site) pairs per chunk of the evaluation
PAIR_CHUNK = 20000
KAPPA = (1.0 - TIE) ** 2


def check_encroachment(topo: Topology, index: SiteIndex, domain, report: Report) -> None:
    """Report every curve edge with a site other than its ends owning part of it; the failure
    names the first such site and a point of the edge it owns.  Figures: ``encroachment_pairs``
    (edge, candidate site) pairs tested, ``encroachment_margin`` the smallest
    ``(d_w^2 - (1 - TIE)^2 min(d_a^2, d_b^2)) / d_w^2`` found (< 0: encroached)."""
    E, EC = topo.E, topo.EC
    if not len(E):
        return
    who = np.full(len(E), -1, dtype=np.int64)
    where = np.full((len(E), 2), np.nan)
    pairs, margin = 0, np.inf
    for c in np.unique(EC):
        k = np.flatnonzero(EC == c)
        w, z, n, m = _encroachers(topo, index, domain.curves[int(c)], k)
        who[k], where[k] = w, z
        pairs, margin = pairs + n, min(margin, m)
    report.figures["encroachment_pairs"] = pairs
    report.figures["encroachment_margin"] = float(margin) if pairs else None
    report.add_many("curves.encroached", who >= 0,
                    lambda i: f"curve edge {ids_tuple(E[i])} (curve {EC[i]}) is encroached by node {who[i]}",
                    lambda i: where[i], lambda i: (E[i, 0], E[i, 1], who[i]))


#: an elliptical arc edge spanning at most this angle is bounded by the triangle of its chord
#: and end tangents; a longer one by a square about its middle
TANGENT_HULL_SPAN = 2.0 * math.pi / 3.0
#: safety factor on the sampled bound of |c''| in the generic hull's padding (see
#: :func:`_sampled_box`)
CURVATURE_SAFETY = 4.0


def _sample_fractions() -> np.ndarray:
    """The ``GENERIC_SAMPLES + 1`` equally spaced fractions of an edge sampled on generic curves."""
    return np.linspace(0.0, 1.0, GENERIC_SAMPLES + 1)


def _sampled_box(curve, ta: np.ndarray, tb: np.ndarray) -> np.ndarray:
    """Four corners per edge (k, 4, 2) of a box holding a generic curve between ta and tb: the
    box, aligned with the edge's chord, of ``GENERIC_SAMPLES + 1`` sampled points, widened on
    every side by the most the curve can stray from the polyline through them.

    Between samples ``dt`` apart the curve stays within ``K dt^2 / 8`` of their chord when
    ``|c''| <= K``; K is estimated from the sampled derivatives as ``max |c'(t_i+1) - c'(t_i)|
    / dt`` times ``CURVATURE_SAFETY`` (a sampled bound, like the rest of the generic path).  A
    box along the chord is as thin as the curve piece is straight: under a strongly anisotropic
    metric its far corners stay a few metric units away, where a square of the edge's length
    (the bound before) reached across dozens of thin cells and made its candidates many."""
    k, s = len(ta), _sample_fractions()
    t = (ta[:, None] + (tb - ta)[:, None] * s).ravel()
    z = np.asarray(curve.point(t), dtype=float).reshape(k, len(s), 2)
    g = np.asarray(curve.derivative(t), dtype=float).reshape(k, len(s), 2)
    dg = np.diff(g, axis=1)
    dt = np.abs(tb - ta) / GENERIC_SAMPLES
    pad = CURVATURE_SAFETY * np.hypot(dg[..., 0], dg[..., 1]).max(axis=1) * dt / 8.0
    axis = z[:, -1] - z[:, 0]
    short = np.hypot(axis[:, 0], axis[:, 1]) <= 1e-12 * np.abs(z).max(axis=(1, 2)).clip(1.0)
    axis[short] = g[short, GENERIC_SAMPLES // 2]        # a closed piece: the middle tangent
    axis /= np.maximum(np.hypot(axis[:, 0], axis[:, 1]), 1e-300)[:, None]
    axis[np.hypot(axis[:, 0], axis[:, 1]) < 0.5] = (1.0, 0.0)
    normal = np.column_stack([-axis[:, 1], axis[:, 0]])
    along = np.einsum("kni,ki->kn", z, axis)
    across = np.einsum("kni,ki->kn", z, normal)
    # the rounding of the projections, about the coordinates' size
    pad = pad + 1e-12 * np.abs(z).max(axis=(1, 2))
    lo_u, hi_u = along.min(axis=1) - pad, along.max(axis=1) + pad
    lo_v, hi_v = across.min(axis=1) - pad, across.max(axis=1) + pad
    corners = [(u, v) for u in (lo_u, hi_u) for v in (lo_v, hi_v)]
    return np.stack([u[:, None] * axis + v[:, None] * normal for u, v in corners], axis=1)


def _hulls(curve, ta: np.ndarray, tb: np.ndarray) -> np.ndarray:
    """Four points per edge (k, 4, 2) whose convex hull holds the curve between ta and tb: the
    chord of a segment; for an elliptical arc spanning at most ``TANGENT_HULL_SPAN`` the chord
    and the meeting point of the end tangents (an affine image of a circular arc below pi
    lies in that triangle), for a longer one the square about ``c((ta + tb) / 2)`` whose half
    side is ``max|c'| (tb - ta) / 2``; for other curves the sampled box of
    :func:`_sampled_box`."""
    if not isinstance(curve, (Segment, EllipticalArc)):
        return _sampled_box(curve, ta, tb)
    za = np.asarray(curve.point(ta), dtype=float).reshape(-1, 2)
    zb = np.asarray(curve.point(tb), dtype=float).reshape(-1, 2)
    if isinstance(curve, Segment):
        return np.stack([za, zb, za, zb], axis=1)
    mid = np.asarray(curve.point(0.5 * (ta + tb)), dtype=float).reshape(-1, 2)
    rho = 0.5 * max(curve.a, curve.b) * (tb - ta) * (1 + 1e-9)
    corners = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0]])
    out = mid[:, None] + rho[:, None, None] * corners
    short = np.flatnonzero(tb - ta <= TANGENT_HULL_SPAN)
    ga = np.asarray(curve.derivative(ta[short]), dtype=float).reshape(-1, 2)
    gb = np.asarray(curve.derivative(tb[short]), dtype=float).reshape(-1, 2)
    # za + s ga = zb - u gb, solved by Cramer's rule
    det = ga[:, 0] * gb[:, 1] - ga[:, 1] * gb[:, 0]
    rhs = zb[short] - za[short]
    s_ = (rhs[:, 0] * gb[:, 1] - rhs[:, 1] * gb[:, 0]) / det
    apex = za[short] + s_[:, None] * ga
    out[short] = np.stack([za[short], zb[short], apex, apex], axis=1)
    return out


def _encroachers(topo: Topology, index: SiteIndex, curve,
                 k: np.ndarray) -> Tuple[np.ndarray, np.ndarray, int, float]:
    """For curve edges k of ``curve``: the first encroaching site (-1: none), a point of the
    edge it owns, the number of (edge, site) pairs tested and the smallest excess found."""
    P, M, E, EP = topo.P, topo.M, topo.E, topo.EP
    a, b = E[k, 0], E[k, 1]
    ta, tb = EP[k, 0], EP[k, 1]
    hull = _hulls(curve, ta, tb)
    # d_e is convex, so on the hull min(d_a, d_b) <= d_e <= its largest value at a hull point
    reach = [np.sqrt(d2(hull, P[e][:, None], M[e][:, None]).max(axis=1)) for e in (a, b)]
    ei, wi = index.near_hull(hull, np.minimum(*reach) * (1 + 1e-9))
    keep = (wi != a[ei]) & (wi != b[ei])
    ei, wi = ei[keep], wi[keep]
    who = np.full(len(k), -1, dtype=np.int64)
    where = np.full((len(k), 2), np.nan)
    margin = np.inf
    for s in range(0, len(ei), PAIR_CHUNK):
        e, w = ei[s:s + PAIR_CHUNK], wi[s:s + PAIR_CHUNK]
        u, h = _worst_point(topo, curve, k[e], w)
        margin = min(margin, float(h.min()))
        hit = np.flatnonzero(h < 0)[::-1]            # reversed: the first pair of an edge wins
        first = who[e[hit]] < 0
        who[e[hit[first]]] = w[hit[first]]
        t = ta[e[hit[first]]] + u[hit[first]] * (tb - ta)[e[hit[first]]]
        where[e[hit[first]]] = np.asarray(curve.point(t), dtype=float).reshape(-1, 2)
    return who, where, len(ei), margin


class _Pairs:
    """The (edge k, site w) pairs of one chunk with their sites' positions and metrics gathered
    once (shaped (pairs, 1, ...) to broadcast over the fractions tested), since the refinement
    evaluates the same pairs many times."""

    def __init__(self, topo: Topology, k: np.ndarray, w: np.ndarray) -> None:
        P, M, E, EP = topo.P, topo.M, topo.E, topo.EP
        self.ta, self.tb = EP[k, :1], EP[k, 1:]
        self.sites = [(P[x][:, None], M[x][:, None]) for x in (w, E[k, 0], E[k, 1])]


def _excess_at(pairs: _Pairs, z: np.ndarray) -> np.ndarray:
    """``max(q_a, q_b) / d_w^2`` scale-free at the points z (pairs, m, 2) of the pairs' edges:
    < 0 where w is closer than both ends."""
    dw, da, db = (d2(z, p, m) for p, m in pairs.sites)
    return (dw - KAPPA * np.minimum(da, db)) / np.maximum(dw, 1e-300)


def _excess(pairs: _Pairs, curve, u: np.ndarray) -> np.ndarray:
    """:func:`_excess_at` at the fractions u (pairs, m) of the pairs' edges."""
    z = np.asarray(curve.point((pairs.ta + u * (pairs.tb - pairs.ta)).ravel()), dtype=float).reshape(u.shape + (2,))
    return _excess_at(pairs, z)


def _edge_samples(topo: Topology, curve, k: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The points (len(k), len(u), 2) at the fractions u of the edges k, the curve evaluated
    once per distinct edge (the pairs of one edge share them)."""
    edges, inv = np.unique(k, return_inverse=True)
    ta, tb = topo.EP[edges, :1], topo.EP[edges, 1:]
    z = np.asarray(curve.point((ta + u * (tb - ta)).ravel()), dtype=float).reshape(len(edges), len(u), 2)
    return z[inv.ravel()]


def _worst_point(topo: Topology, curve, k: np.ndarray, w: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Per pair (edge k, site w): the fraction u in (0, 1) of the edge where w is closest
    relative to the ends among the points tested, and the excess there (< 0: encroached)."""
    exact = isinstance(curve, (Segment, EllipticalArc))
    pairs = _Pairs(topo, k, w)
    if exact:
        guard = np.linspace(0.0, 1.0, EXACT_GUARD_SAMPLES + 1)
        splits = np.concatenate([_root_fractions(topo, curve, k, w), np.broadcast_to(guard, (len(k), len(guard)))],
                                axis=1)
        splits = np.sort(np.where(np.isfinite(splits), np.clip(splits, 0.0, 1.0), 1.0), axis=1)
        u = 0.5 * (splits[:, 1:] + splits[:, :-1])                  # the middle of each interval
        h = _excess(pairs, curve, u)
    else:
        s = _sample_fractions()
        middles = 0.5 * (s[1:] + s[:-1])
        u = np.broadcast_to(middles, (len(k), len(middles)))
        h = _excess_at(pairs, _edge_samples(topo, curve, k, middles))
    j = np.argmin(h, axis=1)
    rows = np.arange(len(k))
    best_u, best_h = u[rows, j], h[rows, j]
    if exact:
        return best_u, best_h
    # golden-section search of the excess on the two sample intervals around the best middle
    step = 1.0 / GENERIC_SAMPLES
    lo, hi = np.maximum(best_u - 1.5 * step, 0.0), np.minimum(best_u + 1.5 * step, 1.0)
    g = 0.5 * (math.sqrt(5.0) - 1.0)
    for _ in range(REFINE_STEPS):
        x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
        h12 = _excess(pairs, curve, np.column_stack([x1, x2]))
        left = h12[:, 0] < h12[:, 1]
        hi, lo = np.where(left, x2, hi), np.where(left, lo, x1)
        better = h12.min(axis=1) < best_h
        best_u = np.where(better, np.where(left, x1, x2), best_u)
        best_h = np.minimum(best_h, h12.min(axis=1))
    return best_u, best_h


def _root_fractions(topo: Topology, curve, k: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Fractions u of the edge (t = ta + u (tb - ta)) where q_a or q_b vanishes, for a segment
    (roots of two quadratics) or an elliptical arc (two quartics in tan(phi / 2)); NaN pads."""
    P, M, E, EP = topo.P, topo.M, topo.E, topo.EP
    ta, tb = EP[k, 0], EP[k, 1]
    if isinstance(curve, Segment):
        z0 = np.asarray(curve.point(ta), dtype=float).reshape(-1, 2)
        D = np.asarray(curve.point(tb), dtype=float).reshape(-1, 2) - z0

        def coeffs(x: np.ndarray) -> np.ndarray:
            """d_x^2 along z0 + u D as A u^2 + 2 B u + C: columns (A, 2B, C)."""
            g, Mx = z0 - P[x], M[x]
            MD = np.einsum("kij,kj->ki", Mx, D)
            return np.column_stack([np.einsum("ki,ki->k", D, MD), 2 * np.einsum("ki,ki->k", g, MD),
                                    d2(g, 0.0, Mx)])

        def fraction(r: np.ndarray) -> np.ndarray:
            return r
    else:
        theta, tm = tb - ta, 0.5 * (ta + tb)
        cr, sr = math.cos(curve.rotation), math.sin(curve.rotation)
        U0, V0 = curve.a * np.array([cr, sr]), curve.b * np.array([-sr, cr])
        U = np.cos(tm)[:, None] * U0 + np.sin(tm)[:, None] * V0          # z = C + cos(phi) U + sin(phi) V
        V = -np.sin(tm)[:, None] * U0 + np.cos(tm)[:, None] * V0          # with t = tm + phi
        X = np.tan(0.25 * theta)                                         # |tan(phi / 2)| at the ends

        def coeffs(x: np.ndarray) -> np.ndarray:
            """(1 + x^2)^2 d_x^2, x = tan(phi / 2), as a quartic in y = x / X, highest power first
            (from c0 + c1 cos + s1 sin + c2 cos 2phi + s2 sin 2phi)."""
            g, Mx = curve.center - P[x], M[x]
            MU, MV = np.einsum("kij,kj->ki", Mx, U), np.einsum("kij,kj->ki", Mx, V)
            uu, vv, uv = (np.einsum("ki,ki->k", U, MU), np.einsum("ki,ki->k", V, MV),
                          np.einsum("ki,ki->k", U, MV))
            c0 = d2(g, 0.0, Mx) + 0.5 * (uu + vv)
            c1, s1 = 2 * np.einsum("ki,ki->k", g, MU), 2 * np.einsum("ki,ki->k", g, MV)
            c2, s2 = 0.5 * (uu - vv), uv
            p = np.column_stack([c0 - c1 + c2, 2 * s1 - 4 * s2, 2 * c0 - 6 * c2, 2 * s1 + 4 * s2, c0 + c1 + c2])
            return p * X[:, None] ** np.arange(4, -1, -1)

        def fraction(r: np.ndarray) -> np.ndarray:
            return (2.0 * np.arctan(r * X[:, None]) + 0.5 * theta[:, None]) / theta[:, None]
    cw = coeffs(w)
    return np.concatenate([fraction(_real_roots(cw - KAPPA * coeffs(e))) for e in (E[k, 0], E[k, 1])], axis=1)


def _real_roots(p: np.ndarray) -> np.ndarray:
    """Real parts of the roots of the polynomials p (k, n + 1), highest power first, whose
    imaginary part is below 1e-6 (1 + |root|): every real root and the near-real pairs of a
    near-double root (extra split points do no harm).  Companion eigenvalues; a vanishing
    leading coefficient is raised to 1e-13 of the largest, which moves the lost roots far
    outside the edge."""
    p = p / np.maximum(np.abs(p).max(axis=1, keepdims=True), 1e-300)
    lead = p[:, 0].copy()
    tiny = 1e-13
    p[:, 0] = np.where(np.abs(lead) < tiny, np.where(lead < 0, -tiny, tiny), lead)
    n = p.shape[1] - 1
    C = np.zeros((len(p), n, n))
    C[:, 0, :] = -p[:, 1:] / p[:, :1]
    C[:, np.arange(1, n), np.arange(n - 1)] = 1.0
    r = np.linalg.eigvals(C) if len(p) else np.zeros((0, n), dtype=complex)
    return np.where(np.abs(r.imag) <= 1e-6 * (1 + np.abs(r.real)), r.real, np.nan)
