"""Hessian recovery from nodal values on a triangle mesh: least-squares quadratic fits.

Method: at every node ``i`` the values at the nodes of a patch around it are fitted, in the
least-squares sense, by a quadratic in local coordinates

    u(x) ~ a0 + a1 X + a2 Y + a3 X^2 + a4 X Y + a5 Y^2,   (X, Y) = W (x - x_i),

and the recovered Hessian is ``W [[2 a3, a4], [a4, 2 a5]] W``.  The patch starts as the
nodes of the elements that contain ``i`` (for tria6 the mid-side nodes count too) and grows
by one ring of elements at a time, for those nodes only, while it has fewer than
``MIN_PATCH_POINTS`` nodes or its fit is ill-conditioned (boundary nodes, low valence), up
to ``MAX_RINGS`` rings.  ``W`` whitens the patch: it is the inverse square root of the
second moment of the offsets ``x - x_i``, so the monomials are of order one in every
direction, the conditioning test is scale-free, and stretched (anisotropic) patches are
as well posed as isotropic ones.

Properties: a quadratic is reproduced exactly (up to rounding) at every node whose patch
fit is well posed, interior and boundary alike, since the fit has the quadratic itself as a
zero-residual solution; on smooth functions the recovered Hessian converges at first order
in the mesh size (second order on symmetric patches), measured in ``tests/test_recovery.py``.

Everything is array-based: the 21 distinct entries of the 6x6 normal matrices are
accumulated over (node, patch node) pairs with ``np.bincount`` and all systems are solved
in one batched call.
"""
from __future__ import annotations

from typing import Tuple

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike

from ..errors import MetricError

#: a patch needs this many nodes (the node itself included); one more than the six
#: coefficients, so that the fit is over-determined (tria3 interior nodes of valence 6 and up
#: are fitted on their first ring; valence 5 and boundary nodes take a second ring)
MIN_PATCH_POINTS = 7
#: smallest accepted ratio of the extreme eigenvalues of the scaled normal matrix
MIN_RCOND = 1e-9
#: largest patch, in rings of elements around the node
MAX_RINGS = 4


def check_mesh(points: ArrayLike, triangles: ArrayLike, values: ArrayLike,
               source: str = "from_field") -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validated ``(points (N,2) float, triangles (T,3|6) int64, values (N,k) float)``.

    Raises :class:`MetricError` naming the array and the reason: wrong shapes, indices out of
    range, non-finite coordinates or values (with the first offending node), fewer than six
    nodes (a quadratic has six coefficients).
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise MetricError(f"{source}: points must have shape (N, 2), got {pts.shape}")
    tri = np.asarray(triangles)
    if tri.ndim != 2 or tri.shape[1] not in (3, 6) or not len(tri):
        raise MetricError(f"{source}: triangles must have shape (T, 3) or (T, 6) with T >= 1, "
                          f"got {tri.shape}")
    if not np.issubdtype(tri.dtype, np.integer):
        raise MetricError(f"{source}: triangles must hold integer node indices, got {tri.dtype}")
    tri = tri.astype(np.int64)
    vals = np.asarray(values, dtype=float)
    if vals.ndim == 1:
        vals = vals[:, None]
    if vals.ndim != 2 or len(vals) != len(pts) or vals.shape[1] < 1:
        raise MetricError(f"{source}: values must have shape (N,) or (N, k) with N = {len(pts)} "
                          f"(one row per point), got {np.shape(values)}")
    if len(pts) < 6:
        raise MetricError(f"{source}: need at least 6 nodes to fit quadratics, got {len(pts)}")
    if tri.min() < 0 or tri.max() >= len(pts):
        raise MetricError(f"{source}: triangles refer to nodes outside 0..{len(pts) - 1} "
                          f"(found {tri.min()}..{tri.max()})")
    for name, arr in (("points", pts), ("values", vals)):
        bad = ~np.isfinite(arr).all(axis=1)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            x, y = pts[i] if np.isfinite(pts[i]).all() else (np.nan, np.nan)
            raise MetricError(f"{source}: {name} at node {i} is not finite ({arr[i].tolist()}); "
                              f"{int(bad.sum())} such node(s)", point=(x, y))
    return pts, tri, vals


def _adjacency(n: int, tri: np.ndarray) -> sp.csr_matrix:
    """Node-to-node adjacency (boolean CSR, diagonal included): nodes sharing an element."""
    k = tri.shape[1]
    rows = np.repeat(tri, k, axis=1).ravel()
    cols = np.tile(tri, (1, k)).ravel()
    adj = sp.csr_matrix((np.ones(len(rows), dtype=bool), (rows, cols)), shape=(n, n))
    adj.sum_duplicates()
    return adj


#: the 21 (row, column) pairs of the upper triangle of a 6x6 matrix
_PAIRS = [(r, c) for r in range(6) for c in range(r, 6)]


def _whitening(d: np.ndarray, owner: np.ndarray, n: int) -> np.ndarray:
    """Per patch the symmetric ``W = C^(-1/2)`` of its offsets' second moment ``C`` (n, 2, 2).

    In ``X = W (x - x_i)`` every patch is spread alike in all directions, so the fit's
    conditioning does not depend on how stretched the mesh is (a patch of 100:1 elements
    is as well posed as an isotropic one).  Collinear patches get ``W = 0`` (degenerate).
    """
    cnt = np.maximum(np.bincount(owner, minlength=n), 1)
    cxx = np.bincount(owner, weights=d[:, 0] * d[:, 0], minlength=n) / cnt
    cxy = np.bincount(owner, weights=d[:, 0] * d[:, 1], minlength=n) / cnt
    cyy = np.bincount(owner, weights=d[:, 1] * d[:, 1], minlength=n) / cnt
    det = cxx * cyy - cxy * cxy
    ok = det > 1e-24 * np.maximum(cxx + cyy, 1e-300) ** 2
    s = np.sqrt(np.where(ok, det, 1.0))
    t = np.sqrt(np.where(ok, cxx + cyy + 2.0 * s, 1.0))
    ra, rb, rc = (cxx + s) / t, cxy / t, (cyy + s) / t          # C^(1/2)
    rdet = np.where(ok, ra * rc - rb * rb, 1.0)
    W = np.zeros((n, 2, 2))
    W[:, 0, 0], W[:, 0, 1], W[:, 1, 0], W[:, 1, 1] = rc / rdet, -rb / rdet, -rb / rdet, ra / rdet
    W[~ok] = 0.0
    return W


def _fit(pts: np.ndarray, vals: np.ndarray, patch: sp.csr_matrix,
         nodes: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quadratic fits at ``nodes`` over the rows of ``patch`` (CSR, one row per node).

    Returns ``(hessians (n,k,2,2), rcond (n,), count (n,))``: the recovered Hessians of the
    ``k`` fields, the conditioning of each normal matrix (in whitened coordinates, see
    :func:`_whitening`) and each patch's size.
    """
    n = len(nodes)
    counts = np.diff(patch.indptr)
    owner = np.repeat(np.arange(n), counts)
    d = pts[patch.indices] - pts[nodes][owner]
    W = _whitening(d, owner, n)
    Wo = W[owner]
    X = Wo[:, 0, 0] * d[:, 0] + Wo[:, 0, 1] * d[:, 1]
    Y = Wo[:, 1, 0] * d[:, 0] + Wo[:, 1, 1] * d[:, 1]
    phi = np.stack([np.ones_like(X), X, Y, X * X, X * Y, Y * Y], axis=1)
    G = np.empty((n, 6, 6))
    for r, c in _PAIRS:
        G[:, r, c] = G[:, c, r] = np.bincount(owner, weights=phi[:, r] * phi[:, c], minlength=n)
    u = vals[patch.indices]
    rhs = np.stack([np.stack([np.bincount(owner, weights=phi[:, r] * u[:, j], minlength=n)
                              for j in range(u.shape[1])], axis=1) for r in range(6)], axis=1)
    ev = np.linalg.eigvalsh(G)
    rcond = ev[:, 0] / np.maximum(ev[:, -1], 1e-300)
    ok = rcond > MIN_RCOND
    coef = np.zeros((n, 6, u.shape[1]))
    if ok.any():
        coef[ok] = np.linalg.solve(G[ok], rhs[ok])
    HX = np.empty((n, u.shape[1], 2, 2))
    HX[..., 0, 0] = 2.0 * coef[:, 3]
    HX[..., 0, 1] = HX[..., 1, 0] = coef[:, 4]
    HX[..., 1, 1] = 2.0 * coef[:, 5]
    # u = q(W d): the Hessian in x is W^T H_X W (W symmetric)
    H = np.einsum("nab,nkbc,ncd->nkad", W, HX, W)
    return H, rcond, counts


def recover_hessian(points: ArrayLike, triangles: ArrayLike, values: ArrayLike) -> np.ndarray:
    """Hessians of nodal fields by least-squares quadratic fits over growing node patches.

    ``points`` (N, 2); ``triangles`` (T, 3) tria3 or (T, 6) tria6 (corners first, then the
    mid-side nodes; every node of an element counts as a patch neighbour, so the order of the
    last three does not matter here); ``values`` (N,) or (N, k).  Returns the symmetric
    Hessians, (N, 2, 2) for (N,) values and (N, k, 2, 2) for (N, k), in value units per
    length unit squared.  Exact on quadratics; see the module docstring for the method.
    Nodes that no element uses, and the rare nodes whose patch stays degenerate after
    ``MAX_RINGS`` rings (all its nodes nearly on one conic), get the Hessian of their
    nearest fitted node.

    Raises :class:`MetricError` for bad input (see :func:`check_mesh`) and when no node's
    patch fits (a mesh of a single strip, say).
    """
    pts, tri, vals = check_mesh(points, triangles, values, "recover_hessian")
    n = len(pts)
    adj = _adjacency(n, tri)
    used = np.diff(adj.indptr) > 0
    H = np.zeros((n, vals.shape[1], 2, 2))
    todo = np.flatnonzero(used)
    patch = adj[todo]
    ring_step = adj.astype(np.int32)
    for ring in range(1, MAX_RINGS + 1):
        h, rcond, counts = _fit(pts, vals, patch, todo)
        # the last ring takes any well-posed fit (a mesh of fewer than 7 nodes, say)
        good = (rcond > MIN_RCOND) & ((counts >= MIN_PATCH_POINTS) | (ring == MAX_RINGS))
        H[todo[good]] = h[good]
        todo, patch = todo[~good], patch[~good]
        if not len(todo):
            break
        patch = ((patch.astype(np.int32) @ ring_step) > 0).tocsr()
    fitted = used.copy()
    fitted[todo] = False
    if not fitted.any():
        i = int(todo[0])
        raise MetricError(f"recover_hessian: no node's patch fits a quadratic, even after "
                          f"{MAX_RINGS} rings (node {i}, say); the mesh is too small or too thin",
                          point=tuple(pts[i]))
    if not fitted.all():
        from scipy.spatial import cKDTree
        idx = np.flatnonzero(fitted)
        _, near = cKDTree(pts[idx]).query(pts[~fitted])
        H[~fitted] = H[idx[near]]
    return H[:, 0] if np.asarray(values).ndim == 1 else H
