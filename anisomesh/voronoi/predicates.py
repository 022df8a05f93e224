"""Vectorised anisotropic predicates: metric distances, Voronoi vertices, angles, wedges.

Conventions (docs/design.md section 1): a site v with tensor M_v measures ``d_v(q)^2 =
(q - v)^T M_v (q - v)``.  The Voronoi vertex of sites (a, b, c) is a point q with
``d_a(q) = d_b(q) = d_c(q)``; its common squared distance is ``r2``.  All functions work on
stacks: ``P`` has shape (n, 3, 2) (the three sites of n triangles) and ``M`` (n, 3, 2, 2).
"""
from __future__ import annotations

from typing import Tuple

import numpy as np

#: Newton iterations for the Voronoi vertex; convergence is quadratic from the averaged
#: circumcentre, so a handful suffices when a root is near.
NEWTON_STEPS = 8


def dist2(q: np.ndarray, v: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Squared metric distance ``(q - v)^T M (q - v)``, broadcasting over leading axes."""
    d = q - v
    x, y = d[..., 0], d[..., 1]
    return M[..., 0, 0] * x * x + (M[..., 0, 1] + M[..., 1, 0]) * x * y + M[..., 1, 1] * y * y


def bilinear(u: np.ndarray, M: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``u^T M v`` over leading axes, written out by components (a three-operand einsum
    costs several times more on long stacks)."""
    u0, u1, v0, v1 = u[..., 0], u[..., 1], v[..., 0], v[..., 1]
    return (M[..., 0, 0] * u0 * v0 + M[..., 0, 1] * u0 * v1
            + M[..., 1, 0] * u1 * v0 + M[..., 1, 1] * u1 * v1)


def circumcentres_in_metric(P: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Circumcentres of the triangles ``P`` (n,3,2) in one metric per triangle ``M`` (n,2,2).

    Solves ``2 (b - a)^T M q = b^T M b - a^T M a`` (and the same for c): the point equidistant
    from the three sites when all of them use ``M``.  Degenerate triangles give NaN.
    """
    a, b, c = P[:, 0], P[:, 1], P[:, 2]
    Mb_a = np.einsum("nij,nj->ni", M, b - a)
    Mc_a = np.einsum("nij,nj->ni", M, c - a)
    A = np.stack([Mb_a, Mc_a], axis=1)  # rows: (b-a)^T M, (c-a)^T M
    # relative to a: (b-a)^T M (q-a) = |b-a|_M^2 / 2
    rhs = 0.5 * np.stack([np.einsum("ni,ni->n", Mb_a, b - a), np.einsum("ni,ni->n", Mc_a, c - a)], axis=1)
    det = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
    scale = np.abs(A).max(axis=(1, 2)) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        x = (rhs[:, 0] * A[:, 1, 1] - A[:, 0, 1] * rhs[:, 1]) / det
        y = (A[:, 0, 0] * rhs[:, 1] - rhs[:, 0] * A[:, 1, 0]) / det
    out = a + np.stack([x, y], axis=1)
    out[np.abs(det) <= 1e-14 * scale] = np.nan
    return out


def voronoi_vertices_newton(P: np.ndarray, M: np.ndarray, q0: np.ndarray | None = None
                            ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Voronoi vertices of n site triples by Newton on the two bisector conics.

    Starts from the circumcentre in the averaged metric (or ``q0``).  Returns ``(q, r2, ok)``:
    the vertices (n,2), their common squared distance (n,), and whether Newton converged to a
    point with relative residual below 1e-12.  Which root it found is checked by the caller
    (nearest-site test); failures go to the all-roots solver.
    """
    a, b, c = P[:, 0], P[:, 1], P[:, 2]
    Ma, Mb, Mc = M[:, 0], M[:, 1], M[:, 2]
    q = circumcentres_in_metric(P, M.mean(axis=1)) if q0 is None else q0.copy()
    bad = ~np.isfinite(q).all(axis=1)
    q[bad] = P[bad].mean(axis=1)
    # tensor components, contiguous (the loop below is component arithmetic throughout)
    comps = [tuple(np.ascontiguousarray(X[:, i, j]) for i, j in ((0, 0), (0, 1), (1, 0), (1, 1)))
             for X in (Ma, Mb, Mc)]
    sites = [(np.ascontiguousarray(v[:, 0]), np.ascontiguousarray(v[:, 1])) for v in (a, b, c)]
    qx, qy = q[:, 0].copy(), q[:, 1].copy()
    for _ in range(NEWTON_STEPS):
        g, f = [], []
        for (m00, m01, m10, m11), (sx, sy) in zip(comps, sites):
            dx, dy = qx - sx, qy - sy
            gx, gy = m00 * dx + m01 * dy, m10 * dx + m11 * dy      # M_s (q - s)
            g.append((gx, gy))
            f.append(dx * gx + dy * gy)                            # d_s(q)^2
        f1, f2 = f[0] - f[1], f[0] - f[2]
        j1x, j1y = 2.0 * (g[0][0] - g[1][0]), 2.0 * (g[0][1] - g[1][1])
        j2x, j2y = 2.0 * (g[0][0] - g[2][0]), 2.0 * (g[0][1] - g[2][1])
        det = j1x * j2y - j1y * j2x
        with np.errstate(divide="ignore", invalid="ignore"):
            sx_ = (f1 * j2y - j1y * f2) / det
            sy_ = (j1x * f2 - f1 * j2x) / det
        finite = np.isfinite(sx_) & np.isfinite(sy_)
        qx -= np.where(finite, sx_, 0.0)
        qy -= np.where(finite, sy_, 0.0)
    q = np.column_stack([qx, qy])
    r2a, r2b, r2c = dist2(q, a, Ma), dist2(q, b, Mb), dist2(q, c, Mc)
    r2 = (r2a + r2b + r2c) / 3.0
    resid = np.maximum(np.abs(r2a - r2b), np.abs(r2a - r2c))
    ok = np.isfinite(r2) & (resid <= 1e-10 * np.maximum(r2, 1e-300)) & (r2 > 0)
    return q, r2, ok


def metric_angles(P: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Angles (radians) of triangles ``P`` (n,3,2) measured by each of the metrics ``M`` (n,k,2,2).

    Returns (n, k, 3): ``out[t, m, i]`` is the angle at vertex i of triangle t in metric m.
    """
    e = [P[:, (i + 1) % 3] - P[:, i] for i in range(3)]  # e_i from vertex i to i+1
    out = np.empty((P.shape[0], M.shape[1], 3))
    for i in range(3):
        u = e[i]                 # i -> i+1
        w = -e[(i + 2) % 3]      # i -> i-1 (i+2)
        u, w = u[:, None], w[:, None]     # against the k metrics of each triangle
        uu, ww, uw = bilinear(u, M, u), bilinear(w, M, w), bilinear(u, M, w)
        with np.errstate(invalid="ignore", divide="ignore"):
            cosv = uw / np.sqrt(uu * ww)
        out[:, :, i] = np.arccos(np.clip(cosv, -1.0, 1.0))
    return out


def orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Twice the signed area of (a, b, c); positive when counter-clockwise."""
    return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])


def in_wedge(q: np.ndarray, v: np.ndarray, Mv: np.ndarray, w: np.ndarray, Mw: np.ndarray) -> np.ndarray:
    """True where q lies in wedge(v, w): ``(q-v)^T M_v (w-v) > 0`` and ``(q-w)^T M_w (v-w) > 0``."""
    s1 = bilinear(q - v, Mv, w - v)
    s2 = bilinear(q - w, Mw, v - w)
    return (s1 > 0) & (s2 > 0)


def wedge_bisector_points(pa: np.ndarray, Ma: np.ndarray, pb: np.ndarray, Mb: np.ndarray) -> np.ndarray:
    """Where the two boundary lines of wedge(a, b) meet the bisector d_a = d_b.

    The boundary through a is ``{q : (q-a)^T M_a (b-a) = 0}``, a line; on it the bisector
    equation is a quadratic in the line parameter.  Returns (k, 4, 2): two roots per line,
    NaN where there is none.  A Voronoi arc of (a, b) leaves the wedge exactly where it
    crosses one of these points (docs/design.md section 3.7: wedges are tested on arcs).  The
    verifier computes the same points with its own code on purpose: it must not trust the
    engine's.
    """
    pts = []
    for o, g in ((pa, np.einsum("kij,kj->ki", Ma, pb - pa)), (pb, np.einsum("kij,kj->ki", Mb, pa - pb))):
        n = np.stack([-g[:, 1], g[:, 0]], axis=1)            # direction of the boundary line
        da, db = o - pa, o - pb
        A = dist2(n, 0.0, Ma) - dist2(n, 0.0, Mb)
        B = bilinear(n, Ma, da) - bilinear(n, Mb, db)
        C = dist2(da, 0.0, Ma) - dist2(db, 0.0, Mb)
        disc = B * B - A * C
        with np.errstate(invalid="ignore", divide="ignore"):
            sq = np.sqrt(disc)
            qq = -(B + np.where(B < 0, -sq, sq))
            for s in (qq / A, C / qq):
                s = np.where(disc >= 0, s, np.nan)
                pts.append(o + s[:, None] * n)
    return np.stack(pts, axis=1)
