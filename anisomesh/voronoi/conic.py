"""All real anisotropic Voronoi vertices of three sites: the real points of two conics.

A point q is equidistant from sites a, b, c, each measuring with its own SPD tensor,
``d_v(q)^2 = (q - v)^T M_v (q - v)``, when ``f_ab = d_a^2 - d_b^2 = 0`` and
``f_ac = d_a^2 - d_c^2 = 0``.  Both are conics; they meet in at most four points.  When the
tensors are equal the conics are lines (one point: the circumcentre in that metric); when they
are close, the usual case, the conics are nearly lines and three of the four intersections run
off towards infinity.  A resultant in x or y degenerates there, so we use the pencil method in
projective coordinates, which treats "line pair with one line near infinity" like any other
degenerate conic:

1. Work in the sites' frame (origin at their centroid, unit = their radius, metrics divided by
   their mean trace) so every quantity is O(1); write both conics as symmetric 3x3 matrices of
   homogeneous coordinates (x, y, 1) and normalise them.
2. Every intersection point lies on every member ``C1 + lam C2`` of the pencil.  The members
   with ``det = 0`` (a cubic in lam) are line pairs through the intersection points.  Split
   each (complex arithmetic: the adjugate gives the lines' crossing point, and adding its
   cross-product matrix leaves a rank-one matrix whose row and column are the two lines) and
   intersect both lines with the other conic (a homogeneous quadratic).
3. Candidates come from all three cubic roots, from C1 and C2 themselves (already degenerate
   when two metrics are equal) and from the circumcentre in the averaged metric.  Each nearly
   real candidate is polished by Newton steps on the original equations; the ones that converge
   (relative residual <= ``RESIDUAL_TOL``) are deduplicated.  Spurious candidates cannot become
   false roots (they fail the residual test); generous candidates guard against missed roots.

``voronoi_vertex_newton_batch`` is the cheap first try: the same Newton polishing from the
circumcentre in the averaged metric only, giving one root (not a chosen one) or NaN.

Returned points are ordered by distance from the sites' centroid (nearest first).  Points
farther than ``FAR_LIMIT`` site radii from the centroid are dropped: they lie near the line at
infinity, where the conics are too ill-conditioned for a meaningful answer, and are never a
Voronoi vertex of a mesh.
"""
from __future__ import annotations

from typing import List, Tuple

import numpy as np
from numpy.typing import ArrayLike

#: accepted relative residual max(|d_a^2-d_b^2|, |d_a^2-d_c^2|) / max(d_a^2, d_b^2, d_c^2);
#: with ``roundoff`` (the verifier's calls) plus ``ROUNDOFF`` units of the rounding error of
#: the squared distances themselves: for a thin tensor ``d^2 = (q - v)^T M (q - v)`` sums
#: terms about anisotropy^2 times larger than itself, so a root of a 2,000:1 layer's sites
#: (campaign seed 297 under an exact layer) kept a residual of 1.1e-10 however far Newton
#: went, and the verifier found no Voronoi vertex for a Delaunay triangle; spurious candidates
#: stay far above either bound.  The engine's fallback keeps the strict bound: with the
#: rounding term, seeds 89 and 297 (whose graded grid ripples at the wall, docs/design.md
#: §7.1 item 8) finished refining, 3.96x their count, with degenerate triangles, instead of
#: running out of time
RESIDUAL_TOL = 1e-10
ROUNDOFF = 64.0
#: roots farther than this many site radii from the sites' centroid are dropped
FAR_LIMIT = 1e8
#: a candidate is polished when |imag| <= IMAG_TOL * (1 + |real|) in the sites' frame
IMAG_TOL = 1e-2
#: polished roots closer than DEDUP_TOL * (1 + |u|) (sites' frame) are one root
DEDUP_TOL = 1e-7
NEWTON_MAX = 60
NEWTON_STEP_TOL = 1e-12


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors, batched over leading axes (faster than np.cross for small ones)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _det3_cols(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """det([a b c]) for column vectors a, b, c (batched)."""
    return np.sum(a * _cross(b, c), axis=-1)


def _frame(P: np.ndarray, M: np.ndarray):
    """Sites' frame: origin, unit length, sites and metrics in it (metrics trace-normalised)."""
    origin = P.mean(axis=1)
    U = P - origin[:, None, :]
    # powers of two: scaling is then exact, and M_a - M_b stays exact for close metrics
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.exp2(np.round(np.log2(np.sqrt(np.max(np.sum(U * U, axis=-1), axis=1)))))
        mscale = np.exp2(np.round(np.log2(np.trace(M, axis1=-2, axis2=-1).mean(axis=1) / 2.0)))
        U = U / scale[:, None, None]
        Mn = M / mscale[:, None, None, None]
    return origin, scale, U, Mn


def _quadric(U: np.ndarray, Mn: np.ndarray) -> np.ndarray:
    """Homogeneous 3x3 matrix of (u - v)^T M (u - v) for each site: (n, 3, 3, 3)."""
    Mv = np.einsum("nkij,nkj->nki", Mn, U)
    c = np.einsum("nki,nki->nk", U, Mv)
    n = U.shape[0]
    Q = np.empty((n, 3, 3, 3))
    Q[:, :, :2, :2] = Mn
    Q[:, :, :2, 2] = -Mv
    Q[:, :, 2, :2] = -Mv
    Q[:, :, 2, 2] = c
    return Q


def _split_lines(D: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """The two (complex) lines of a degenerate symmetric conic D (m, 3, 3).

    For ``D = l m^T + m l^T`` the adjugate is ``-p p^T`` with ``p = l x m``; ``D + [p]_x`` is
    then the rank-one ``2 m l^T``, whose largest row is along l and largest column along m.
    """
    B = np.empty_like(D)                                            # adjugate (symmetric)
    B[:, 0] = _cross(D[:, :, 1], D[:, :, 2])
    B[:, 1] = _cross(D[:, :, 2], D[:, :, 0])
    B[:, 2] = _cross(D[:, :, 0], D[:, :, 1])
    diag = np.diagonal(B, axis1=1, axis2=2)
    i = np.argmax(np.abs(diag), axis=1)
    rows = np.arange(len(D))
    beta = np.sqrt(-diag[rows, i])
    zero = beta == 0
    p = B[rows, :, i] / np.where(zero, 1.0, beta)[:, None]
    p[zero] = 0.0
    R = D.copy()                                                    # D + [p]_x
    R[:, 0, 1] -= p[:, 2]
    R[:, 0, 2] += p[:, 1]
    R[:, 1, 0] += p[:, 2]
    R[:, 1, 2] -= p[:, 0]
    R[:, 2, 0] -= p[:, 1]
    R[:, 2, 1] += p[:, 0]
    k = np.argmax(np.abs(R).reshape(-1, 9), axis=1)
    return R[rows, k // 3, :], R[rows, :, k % 3]


def _line_conic(g: np.ndarray, E: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Both (complex, homogeneous) intersections of lines g (m, 3) with conics E (m, 3, 3)."""
    k = np.argmax(np.abs(g), axis=1)
    z = np.zeros_like(g[:, 0])
    g0, g1, g2 = g[:, 0], g[:, 1], g[:, 2]
    # two points spanning the line: g x e_i for the two axes i other than argmax |g_i|
    x0 = np.stack([z, g2, -g1], axis=1)                             # g x e_0
    x1 = np.stack([-g2, z, g0], axis=1)                             # g x e_1
    x2 = np.stack([g1, -g0, z], axis=1)                             # g x e_2
    r1 = np.where((k == 0)[:, None], x1, x0)
    r2 = np.where((k == 2)[:, None], x1, x2)
    Er1 = np.matmul(E, r1[:, :, None])[:, :, 0]
    Er2 = np.matmul(E, r2[:, :, None])[:, :, 0]
    a = np.sum(r1 * Er1, axis=1)
    b = np.sum(r1 * Er2, axis=1)
    c = np.sum(r2 * Er2, axis=1)
    sq = np.sqrt(b * b - a * c)
    sq = np.where(np.real(np.conj(b) * sq) < 0, -sq, sq)
    q = -(b + sq)
    return q[:, None] * r1 + a[:, None] * r2, c[:, None] * r1 + q[:, None] * r2


def _pencil_candidates(C1: np.ndarray, C2: np.ndarray) -> np.ndarray:
    """Candidate intersection points (n, 20, 2) complex (NaN where none), sites' frame."""
    n = C1.shape[0]
    a = [C1[:, :, j] for j in range(3)]
    b = [C2[:, :, j] for j in range(3)]
    c0 = _det3_cols(*a)
    c1 = _det3_cols(b[0], a[1], a[2]) + _det3_cols(a[0], b[1], a[2]) + _det3_cols(a[0], a[1], b[2])
    c2 = _det3_cols(a[0], b[1], b[2]) + _det3_cols(b[0], a[1], b[2]) + _det3_cols(b[0], b[1], a[2])
    c3 = _det3_cols(*b)
    use_lam = np.abs(c3) >= np.abs(c0)
    # monic cubic in lam (leading c3) or in mu = 1/lam (leading c0)
    lead = np.where(use_lam, c3, c0)
    k2 = np.where(use_lam, c2, c1)
    k1 = np.where(use_lam, c1, c2)
    k0 = np.where(use_lam, c0, c3)
    safe = np.where(lead == 0, 1.0, lead)
    comp = np.zeros((n, 3, 3))
    comp[:, 0, 0] = -k2 / safe
    comp[:, 0, 1] = -k1 / safe
    comp[:, 0, 2] = -k0 / safe
    comp[:, 1, 0] = 1.0
    comp[:, 2, 1] = 1.0
    comp[lead == 0] = 0.0
    comp = np.nan_to_num(comp, nan=0.0, posinf=0.0, neginf=0.0)
    roots = np.linalg.eigvals(comp)                                 # (n, 3) complex
    # members D = alpha C1 + beta C2 with |alpha|, |beta| <= 1
    ul = use_lam[:, None]
    big = np.abs(roots) > 1.0
    alpha = np.where(ul, np.where(big, 1.0 / np.where(big, roots, 1.0), 1.0),
                     np.where(big, 1.0, roots))
    beta = np.where(ul, np.where(big, 1.0, roots),
                    np.where(big, 1.0 / np.where(big, roots, 1.0), 1.0))
    alpha = np.concatenate([np.ones((n, 1)), np.zeros((n, 1)), alpha], axis=1).reshape(-1)
    beta = np.concatenate([np.zeros((n, 1)), np.ones((n, 1)), beta], axis=1).reshape(-1)
    owner = np.repeat(np.arange(n), 5)                              # 5 members per triple
    D = alpha[:, None, None] * C1[owner] + beta[:, None, None] * C2[owner]
    E = np.where((np.abs(alpha) >= np.abs(beta))[:, None, None], C2[owner], C1[owner]).astype(complex)
    l1, l2 = _split_lines(D)
    X = np.stack(_line_conic(l1, E) + _line_conic(l2, E), axis=1)  # (5n, 4, 3)
    X = X.reshape(n, 20, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = X[..., :2] / X[..., 2:]
    return np.where(np.isfinite(u), u, np.nan)


def _circumcentre_avg(U: np.ndarray, Mn: np.ndarray) -> np.ndarray:
    """Circumcentre of the sites in their averaged metric (n, 2); NaN if collinear."""
    A = Mn.mean(axis=1)
    d1 = U[:, 0] - U[:, 1]
    d2 = U[:, 0] - U[:, 2]
    r1 = np.einsum("ni,nij->nj", d1, A)
    r2 = np.einsum("ni,nij->nj", d2, A)
    quad = np.einsum("nki,nij,nkj->nk", U, A, U)
    rhs1 = 0.5 * (quad[:, 0] - quad[:, 1])
    rhs2 = 0.5 * (quad[:, 0] - quad[:, 2])
    det = r1[:, 0] * r2[:, 1] - r1[:, 1] * r2[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        x = (rhs1 * r2[:, 1] - rhs2 * r1[:, 1]) / det
        y = (r1[:, 0] * rhs2 - r2[:, 0] * rhs1) / det
    return np.stack([x, y], axis=-1)


def _residuals(u: np.ndarray, U: np.ndarray, Mn: np.ndarray):
    """Squared distances (n, K, 3) and their gradients' building blocks at points u (n, K, 2)."""
    diff = u[:, :, None, :] - U[:, None, :, :]                  # (n, K, 3, 2)
    Md = np.einsum("nsij,nksj->nksi", Mn, diff)                 # M_v (u - v)
    f = np.einsum("nksi,nksi->nks", diff, Md)
    return f, Md


def _newton_step(u: np.ndarray, C1: np.ndarray, C2: np.ndarray) -> np.ndarray:
    """One Newton step on the conics (u,1) C1 (u,1)^T = (u,1) C2 (u,1)^T = 0 at u (m, 2).

    The conics are evaluated in expanded form ``u^T A u + 2 b^T u + c``: with ``A = M_a - M_b``
    formed once (exact for close metrics) this keeps far from the sites the digits that
    ``d_a^2 - d_b^2`` evaluated as a difference of two large distances would lose.
    """
    F, G = [], []
    for C in (C1, C2):
        g = np.einsum("mij,mj->mi", C[:, :2, :2], u) + C[:, :2, 2]      # A u + b
        F.append(np.einsum("mi,mi->m", u, g) + np.einsum("mi,mi->m", u, C[:, :2, 2]) + C[:, 2, 2])
        G.append(2.0 * g)
    (F1, F2), (J1, J2) = F, G
    det = J1[:, 0] * J2[:, 1] - J1[:, 1] * J2[:, 0]
    ok = np.isfinite(det) & (det != 0)
    sdet = np.where(ok, det, 1.0)
    dx = (F1 * J2[:, 1] - F2 * J1[:, 1]) / sdet
    dy = (J1[:, 0] * F2 - J2[:, 0] * F1) / sdet
    return np.where(ok[:, None], np.stack([dx, dy], axis=-1), np.nan)


def _newton(u: np.ndarray, C1: np.ndarray, C2: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Newton from starts u (n, K, 2) on the conics C1, C2 (n, 3, 3) of the sites' frame.

    Each start runs until its step is below ``NEWTON_STEP_TOL`` relative (a few steps from
    a good candidate; many near double roots, where convergence is linear), at most
    ``NEWTON_MAX`` steps.  Returns the points and whether each converged.
    """
    n, K = u.shape[:2]
    flat = u.reshape(-1, 2).copy()
    owner = np.repeat(np.arange(n), K)
    converged = np.zeros(n * K, dtype=bool)
    active = np.nonzero(np.all(np.isfinite(flat), axis=1))[0]
    for _ in range(NEWTON_MAX):
        if not len(active):
            break
        step = _newton_step(flat[active], C1[owner[active]], C2[owner[active]])
        flat[active] -= step
        size = np.sqrt(np.sum(step * step, axis=1))
        rad = np.sqrt(np.sum(flat[active] ** 2, axis=1))
        done = np.isfinite(size) & (size <= NEWTON_STEP_TOL * (1.0 + rad))
        converged[active[done]] = True
        active = active[np.isfinite(size) & ~done & (rad <= FAR_LIMIT)]
    return flat.reshape(n, K, 2), converged.reshape(n, K)


def relative_residual(q: ArrayLike, P: ArrayLike, M: ArrayLike) -> np.ndarray:
    """max(|d_a^2-d_b^2|, |d_a^2-d_c^2|) / max(d_a^2, d_b^2, d_c^2) at points q.

    ``q`` (n, K, 2), ``P`` (n, 3, 2), ``M`` (n, 3, 2, 2); evaluated in the given coordinates.
    """
    q, P, M = (np.asarray(x, dtype=float) for x in (q, P, M))
    f, _ = _residuals(q, P, M)
    num = np.maximum(np.abs(f[..., 0] - f[..., 1]), np.abs(f[..., 0] - f[..., 2]))
    with np.errstate(divide="ignore", invalid="ignore"):
        return num / np.max(f, axis=-1)


def _conditioning(u: np.ndarray, U: np.ndarray, Mn: np.ndarray) -> np.ndarray:
    """``max_v |q - v|^T |M_v| |q - v| / max_v d_v^2`` at points ``u`` (n, K, 2): how much
    larger than the squared distances the terms they are summed from are (1 for isotropic
    tensors, about the anisotropy squared for thin ones), the factor by which their rounding
    error exceeds the unit roundoff."""
    diff = np.abs(u[:, :, None, :] - U[:, None, :, :])
    terms = np.einsum("nksi,nsij,nksj->nks", diff, np.abs(Mn), diff)
    f, _ = _residuals(u, U, Mn)
    return terms.max(axis=-1) / f.max(axis=-1)


def _as_triples(P: ArrayLike, M: ArrayLike) -> Tuple[np.ndarray, np.ndarray]:
    return (np.asarray(P, dtype=float).reshape(-1, 3, 2),
            np.asarray(M, dtype=float).reshape(-1, 3, 2, 2))


def _setup(P: np.ndarray, M: np.ndarray):
    """Sites' frame and the two normalised conics; ``good`` marks well-posed triples."""
    origin, scale, U, Mn = _frame(P, M)
    good = np.isfinite(scale) & (scale > 0) & np.all(np.isfinite(Mn), axis=(1, 2, 3)) \
        & np.all(np.isfinite(U), axis=(1, 2))
    U = np.where(good[:, None, None], U, 0.0)
    Mn = np.where(good[:, None, None, None], Mn, np.eye(2))
    Q = _quadric(U, Mn)
    C1 = Q[:, 0] - Q[:, 1]
    C2 = Q[:, 0] - Q[:, 2]
    n1 = np.sqrt(np.sum(C1 * C1, axis=(1, 2)))
    n2 = np.sqrt(np.sum(C2 * C2, axis=(1, 2)))
    good &= (n1 > 0) & (n2 > 0)
    C1 = C1 / np.where(n1 > 0, n1, 1.0)[:, None, None]
    C2 = C2 / np.where(n2 > 0, n2, 1.0)[:, None, None]
    return origin, scale, U, Mn, C1, C2, good


def _accept(u: np.ndarray, converged: np.ndarray, U: np.ndarray, Mn: np.ndarray,
            good: np.ndarray, roundoff: bool) -> Tuple[np.ndarray, np.ndarray]:
    """Which polished points are roots (converged, residual, not too far); their radii."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        res = relative_residual(u, U, Mn)
        rad = np.sqrt(np.sum(u * u, axis=-1))
        tol = RESIDUAL_TOL + (ROUNDOFF * np.finfo(float).eps * _conditioning(u, U, Mn) if roundoff else 0.0)
        valid = converged & np.isfinite(res) & (res <= tol) & (rad <= FAR_LIMIT) \
            & good[:, None]
    return valid, rad


def voronoi_vertex_newton_batch(P: ArrayLike, M: ArrayLike, roundoff: bool = False) -> np.ndarray:
    """One root per triple, by Newton from the circumcentre in the averaged metric.

    The cheap first try (docs/design.md section 6.3): ``(n, 2)`` points that satisfy the equations
    like the all-roots solver's (same polishing and acceptance), NaN where Newton failed.
    Which root it reaches is not controlled: callers check it, and fall back to
    :func:`voronoi_vertices_all_roots_batch`.  ``roundoff``: accept a root at the rounding
    error of its squared distances too (see ``RESIDUAL_TOL``; the verifier's calls).
    """
    P, M = _as_triples(P, M)
    if not len(P):
        return np.zeros((0, 2))
    origin, scale, U, Mn, C1, C2, good = _setup(P, M)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        start = _circumcentre_avg(U, Mn)[:, None, :]
        u, converged = _newton(start, C1, C2)
    valid, _ = _accept(u, converged, U, Mn, good, roundoff)
    q = origin + scale[:, None] * u[:, 0]
    return np.where(valid[:, :1], q, np.nan)


def voronoi_vertices_all_roots_batch(P: ArrayLike, M: ArrayLike, roundoff: bool = False) -> np.ndarray:
    """All real equidistant points of many site triples at once.

    Parameters
    ----------
    P : (n, 3, 2) sites (a, b, c) of each triple.
    M : (n, 3, 2, 2) their SPD metric tensors.
    roundoff : accept a root at the rounding error of its squared distances too (see
        ``RESIDUAL_TOL``; the verifier's calls).

    Returns
    -------
    (n, 4, 2) float: the roots of each triple, nearest to the sites' centroid first, padded
    with NaN (a triple has 0 to 4 real roots).
    """
    P, M = _as_triples(P, M)
    n = P.shape[0]
    out = np.full((n, 4, 2), np.nan)
    if n == 0:
        return out
    origin, scale, U, Mn, C1, C2, good = _setup(P, M)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        cand = _pencil_candidates(C1, C2)                            # (n, 20, 2) complex
        re = np.real(cand)
        nearly_real = np.all(np.abs(np.imag(cand)) <= IMAG_TOL * (1.0 + np.abs(re)), axis=-1)
        re = np.where(nearly_real[..., None], re, np.nan)
        start = np.concatenate([re, _circumcentre_avg(U, Mn)[:, None, :]], axis=1)
        u, converged = _newton(start, C1, C2)
    valid, rad = _accept(u, converged, U, Mn, good, roundoff)
    rad = np.where(valid, rad, np.inf)
    order = np.argsort(rad, axis=1, kind="stable")
    u = np.take_along_axis(u, order[..., None], axis=1)
    rad = np.take_along_axis(rad, order, axis=1)
    valid = np.take_along_axis(valid, order, axis=1)
    width = max(1, int(valid.sum(axis=1).max()))                  # valid roots come first
    u, rad, valid = u[:, :width], rad[:, :width], valid[:, :width]
    # drop a root when an earlier (nearer) valid root is within the dedup tolerance
    with np.errstate(invalid="ignore", over="ignore"):
        dist = np.sqrt(np.sum((u[:, :, None, :] - u[:, None, :, :]) ** 2, axis=-1))
        close = dist <= DEDUP_TOL * (1.0 + rad[:, :, None])
    K = u.shape[1]
    earlier = np.tril(np.ones((K, K), dtype=bool), k=-1)
    dup = np.any(close & earlier[None] & valid[:, None, :], axis=2)
    keep = valid & ~dup
    rank = np.cumsum(keep, axis=1) - 1
    rows, cols = np.nonzero(keep & (rank < 4))
    q = origin[:, None, :] + scale[:, None, None] * u
    out[rows, rank[rows, cols]] = q[rows, cols]
    return out


def voronoi_vertices_all_roots(pa: ArrayLike, Ma: ArrayLike, pb: ArrayLike, Mb: ArrayLike,
                               pc: ArrayLike, Mc: ArrayLike, roundoff: bool = False) -> List[Tuple[float, float]]:
    """All real points q with d_a(q) = d_b(q) = d_c(q), each site in its own metric.

    ``pa``, ``pb``, ``pc`` are (2,) sites, ``Ma``, ``Mb``, ``Mc`` their SPD (2, 2) tensors.
    Returns 0 to 4 points ``(x, y)``, nearest to the sites' centroid first (``roundoff`` as
    in :func:`voronoi_vertices_all_roots_batch`).
    """
    P = np.stack([np.asarray(p, dtype=float) for p in (pa, pb, pc)])[None]
    M = np.stack([np.asarray(m, dtype=float) for m in (Ma, Mb, Mc)])[None]
    roots = voronoi_vertices_all_roots_batch(P, M, roundoff)[0]
    return [(float(x), float(y)) for x, y in roots if np.isfinite(x)]
