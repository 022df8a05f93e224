"""Unit ellipses of a metric field, to show the field over a sketch before meshing.

At a point ``p`` the unit ellipse ``{p + x : x^T M(p) x = 1}`` has semi-axes ``h1`` and ``h2``
along the metric's principal directions: it is the shape of an ideal element there.  Pure
numpy; the coin3d drawing is in :mod:`anisomesh.freecad.gui.overlay`.
"""
from __future__ import annotations

import numpy as np


def unit_ellipses(metric, centers: np.ndarray, n: int = 32) -> np.ndarray:
    """(k, n + 1, 2) closed polylines of the unit ellipses of ``metric`` at ``centers`` (k, 2)."""
    centers = np.asarray(centers, dtype=float).reshape(-1, 2)
    M = np.asarray(metric(centers), dtype=float)
    w, v = np.linalg.eigh(M)                              # M = V diag(w) V^T, w > 0
    a = np.linspace(0.0, 2.0 * np.pi, n + 1)
    circle = np.stack([np.cos(a), np.sin(a)], axis=1)    # (n+1, 2)
    local = circle[None, :, :] / np.sqrt(w)[:, None, :]  # scale along the eigenvectors
    return centers[:, None, :] + np.einsum("kij,knj->kni", v, local)


def grid_centers(sg, inside, count: int = 12) -> np.ndarray:
    """About ``count`` x ``count`` grid points over the sketch curves' bounding box that the
    predicate ``inside(xy) -> bool`` (sketch coordinates) accepts."""
    pts = np.vstack([c.point(np.linspace(c.t0, c.t1, 33)) for c in sg.curves])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    step = float(max(hi - lo)) / count
    xs = np.arange(lo[0] + 0.5 * step, hi[0], step)
    ys = np.arange(lo[1] + 0.5 * step, hi[1], step)
    grid = np.array([(x, y) for y in ys for x in xs]).reshape(-1, 2)
    return grid[[bool(inside(p)) for p in grid]] if len(grid) else grid
