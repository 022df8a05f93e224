"""Turn any mesher's output into an :class:`anisomesh.Mesh` and measure it.

Peers return bare points and triangles.  Their boundary edges (edges of one triangle) are
assigned to the nearest domain piece (by the edge midpoint against dense samples of every
piece) and both end nodes are projected onto that piece's exact curve; the projected
parameters fill ``edge_params`` so that the verifier's curve checks can run, and the distance
node-to-projection is the *boundary deviation* reported for the mesher (anisomesh's own
nodes lie on the curves, so it keeps its exact parameters).  Edges along embedded internal
curves are not recovered for peers (no reference case has one).

The table's quality figures come from :func:`anisomesh.verify`; the histograms' per-triangle
angles from :func:`anisomesh.quality.triangle_metric_angles`, the same measure verify
summarises.
"""
from __future__ import annotations

from typing import Tuple

import numpy as np
from scipy.spatial import cKDTree

from anisomesh.mesh import Mesh

from .problem import Problem

GOLDEN = 0.5 * (np.sqrt(5.0) - 1.0)


def orient_ccw(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Triangles reordered counter-clockwise (peers on a -z oriented plane give clockwise ones)."""
    a, b, c = points[tri[:, 0]], points[tri[:, 1]], points[tri[:, 2]]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    out = np.array(tri, dtype=np.int64, copy=True)
    flip = cross < 0
    out[flip, 1], out[flip, 2] = tri[flip, 2], tri[flip, 1]
    return out


def boundary_edges(tri: np.ndarray) -> np.ndarray:
    """Edges that belong to exactly one triangle, as (E, 2) in the triangle's orientation."""
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    key = np.sort(e, axis=1)
    _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return e[cnt[inv.reshape(-1)] == 1]


def project(piece, xy: np.ndarray, t_guess: np.ndarray, width: float, iters: int = 60) -> np.ndarray:
    """Closest parameters on ``piece`` to points ``xy``: golden section on ``t_guess +- width``,
    clipped to the piece interval (vectorised over the points)."""
    lo = np.clip(t_guess - width, piece.ta, piece.tb)
    hi = np.clip(t_guess + width, piece.ta, piece.tb)

    def dist2(t):
        d = piece.points(t) - xy
        return np.einsum("ij,ij->i", d, d)

    x1 = hi - GOLDEN * (hi - lo)
    x2 = lo + GOLDEN * (hi - lo)
    f1, f2 = dist2(x1), dist2(x2)
    for _ in range(iters):
        left = f1 < f2
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        x2n = np.where(left, x1, lo + GOLDEN * (hi - lo))
        x1n = np.where(left, hi - GOLDEN * (hi - lo), x2)
        x1, x2 = x1n, x2n
        f1, f2 = dist2(x1), dist2(x2)
    t = 0.5 * (lo + hi)
    for end in (piece.ta, piece.tb):  # the ends themselves may be closest
        te = np.full_like(t, end)
        t = np.where(dist2(te) < dist2(t), te, t)
    return t


def curve_edges(prob: Problem, points: np.ndarray, tri: np.ndarray, samples: int = 400):
    """Recover curve edges of a peer mesh: ``(edges, edge_curve, edge_params, deviation)``.

    ``deviation`` is the distance of each boundary node (per edge end, (E, 2)) from its
    projection on the exact curve.
    """
    be = boundary_edges(tri)
    ts = [np.linspace(p.ta, p.tb, samples + 1) for p in prob.pieces]
    sxy = np.vstack([p.points(t) for p, t in zip(prob.pieces, ts)])
    sid = np.repeat(np.arange(len(prob.pieces)), samples + 1)
    st = np.concatenate(ts)
    tree = cKDTree(sxy)
    _, near = tree.query(0.5 * (points[be[:, 0]] + points[be[:, 1]]))
    piece_of = sid[near]
    params = np.zeros((len(be), 2))
    dev = np.zeros((len(be), 2))
    for k in np.unique(piece_of):
        sel = np.nonzero(piece_of == k)[0]
        p = prob.pieces[int(k)]
        width = 2.0 * (p.tb - p.ta) / samples
        for j in (0, 1):
            xy = points[be[sel, j]]
            own = sid == k
            _, n2 = cKDTree(sxy[own]).query(xy)
            t = project(p, xy, st[own][n2], width)
            params[sel, j] = t
            dev[sel, j] = np.hypot(*(p.points(t) - xy).T)
    swap = params[:, 0] > params[:, 1]
    be[swap] = be[swap][:, ::-1]
    params[swap] = params[swap][:, ::-1]
    dev[swap] = dev[swap][:, ::-1]
    curve = np.array([prob.pieces[int(k)].curve_id for k in piece_of], dtype=np.int64)
    return be.astype(np.int64), curve, params, dev


def to_mesh(prob: Problem, domain, points: np.ndarray, tri: np.ndarray) -> Tuple[Mesh, np.ndarray]:
    """A peer's output as an :class:`anisomesh.Mesh` plus the boundary node deviations."""
    points = np.asarray(points, dtype=float)
    tri = orient_ccw(points, np.asarray(tri, dtype=np.int64))
    edges, curve, params, dev = curve_edges(prob, points, tri)
    mesh = Mesh(points=points, triangles=tri, regions=np.zeros(len(tri), dtype=np.int64),
                edges=edges, edge_curve=curve, edge_params=params,
                exempt=np.zeros(len(tri), dtype=bool), curves=list(domain.curves))
    return mesh, dev


def exact_deviation(mesh: Mesh) -> np.ndarray:
    """Distance of the curve nodes of a mesh that carries exact parameters from their curves."""
    if not len(mesh.edges):
        return np.zeros((0, 2))
    out = np.zeros((len(mesh.edges), 2))
    for c in np.unique(mesh.edge_curve):
        sel = mesh.edge_curve == c
        curve = mesh.curves[int(c)]
        for j in (0, 1):
            xy = np.asarray(curve.point(mesh.edge_params[sel, j]), dtype=float).reshape(-1, 2)
            out[sel, j] = np.hypot(*(xy - mesh.points[mesh.edges[sel, j]]).T)
    return out


