"""Point location in a triangle mesh, vectorised: which triangle holds each query point.

A uniform grid of buckets covers the mesh's bounding box (about ``CELLS_PER_TRIANGLE``
cells per triangle, square cells); every triangle is registered in each cell its bounding
box overlaps.  A query is tested, all queries at once as (query, candidate) pairs, against
the triangles of its cell only: every triangle that can hold it is among them, so the
answer is exact, and a point that no candidate holds lies outside the mesh (it then gets its
nearest mesh node, from a k-d tree).  A triangle whose bounding box spans many cells is
registered in all of them, so very long slivers cost registrations, not wrong answers.

Among the triangles holding a point (it may lie on an edge) the one with the largest
smallest barycentric coordinate wins, ties to the lowest index: the answer is deterministic.
"""
from __future__ import annotations

from typing import Tuple

import numpy as np
from scipy.spatial import cKDTree

#: grid cells per triangle (about; square cells over the bounding box)
CELLS_PER_TRIANGLE = 1.0
#: barycentric coordinates down to ``-INSIDE_TOL`` count as inside (points on edges)
INSIDE_TOL = 1e-10
#: queries per chunk (bounds the (query, candidate) pair temporaries)
CHUNK = 200_000


class MeshLocator:
    """Locate points in the triangles ``triangles`` (T, 3) of the nodes ``points`` (N, 2)."""

    def __init__(self, points: np.ndarray, triangles: np.ndarray):
        self.points = np.asarray(points, dtype=float)
        self.triangles = np.asarray(triangles, dtype=np.int64)
        corners = self.points[self.triangles]                     # (T, 3, 2)
        self._node_tree = cKDTree(self.points)
        # affine map to barycentrics: (l1, l2) = inv(e) (q - p0), l0 = 1 - l1 - l2
        e = np.stack([corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]], axis=2)
        det = e[:, 0, 0] * e[:, 1, 1] - e[:, 0, 1] * e[:, 1, 0]
        safe = np.where(det != 0.0, det, 1.0)
        self._inv = np.stack([np.stack([e[:, 1, 1], -e[:, 0, 1]], axis=1),
                              np.stack([-e[:, 1, 0], e[:, 0, 0]], axis=1)], axis=1) / safe[:, None, None]
        self._inv[det == 0.0] = np.nan  # a degenerate triangle holds nothing
        self._origin = corners[:, 0]
        self._build_grid(corners.min(axis=1), corners.max(axis=1))

    def _build_grid(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Buckets: CSR ``_cell_start`` / ``_cell_tris`` of the triangles overlapping each cell."""
        self._lo = lo.min(axis=0)
        span = np.maximum(hi.max(axis=0) - self._lo, 1e-300)
        cell = np.sqrt(span[0] * span[1] / max(1.0, CELLS_PER_TRIANGLE * len(lo)))
        cell = max(cell, float(span.max()) / 4096.0)
        self._cell = cell
        self._shape = np.maximum(1, np.ceil(span / cell).astype(np.int64))  # (nx, ny)
        i0, i1 = self._index(lo), self._index(hi)
        width = i1 - i0 + 1
        counts = width[:, 0] * width[:, 1]
        tri = np.repeat(np.arange(len(lo)), counts)
        k = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        cx = i0[tri, 0] + k % width[tri, 0]
        cy = i0[tri, 1] + k // width[tri, 0]
        cells = cy * self._shape[0] + cx
        order = np.argsort(cells, kind="stable")
        self._cell_tris = tri[order]
        self._cell_start = np.searchsorted(cells[order], np.arange(self._shape[0] * self._shape[1] + 1))

    def _index(self, xy: np.ndarray) -> np.ndarray:
        """Cell indices (ix, iy) of points, clipped to the grid."""
        ij = np.floor((xy - self._lo) / self._cell).astype(np.int64)
        return np.clip(ij, 0, self._shape - 1)

    def _locate_chunk(self, q: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        tri = np.full(len(q), -1, dtype=np.int64)
        bary = np.zeros((len(q), 3))
        ij = np.floor((q - self._lo) / self._cell).astype(np.int64)
        in_grid = np.all((ij >= 0) & (ij < self._shape), axis=1) & np.isfinite(q).all(axis=1)
        qi = np.flatnonzero(in_grid)
        c = ij[qi, 1] * self._shape[0] + ij[qi, 0]
        start, count = self._cell_start[c], self._cell_start[c + 1] - self._cell_start[c]
        owner = np.repeat(qi, count)
        k = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        cand = self._cell_tris[np.repeat(start, count) + k]
        d = q[owner] - self._origin[cand]
        inv = self._inv[cand]
        l1 = inv[:, 0, 0] * d[:, 0] + inv[:, 0, 1] * d[:, 1]
        l2 = inv[:, 1, 0] * d[:, 0] + inv[:, 1, 1] * d[:, 1]
        b = np.stack([1.0 - l1 - l2, l1, l2], axis=1)
        score = b.min(axis=1)
        hold = np.flatnonzero(score >= -INSIDE_TOL)         # NaN (degenerate) compares False
        # best per query: largest score, then lowest triangle index; the first of each run
        order = hold[np.lexsort((cand[hold], -score[hold], owner[hold]))]
        first = order[np.r_[True, owner[order][1:] != owner[order][:-1]]] if len(order) else order
        tri[owner[first]] = cand[first]
        bary[owner[first]] = b[first]
        return tri, bary

    def locate(self, q: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """``(triangle (Q,), barycentrics (Q, 3))``; triangle -1 marks points outside the mesh."""
        q = np.asarray(q, dtype=float).reshape(-1, 2)
        tri = np.full(len(q), -1, dtype=np.int64)
        bary = np.zeros((len(q), 3))
        for s in range(0, len(q), CHUNK):
            tri[s:s + CHUNK], bary[s:s + CHUNK] = self._locate_chunk(q[s:s + CHUNK])
        return tri, bary

    def nearest_node(self, q: np.ndarray) -> np.ndarray:
        """Index of the nearest mesh node of each query (ties: the lowest index)."""
        return np.asarray(self._node_tree.query(np.asarray(q, dtype=float).reshape(-1, 2))[1], dtype=np.int64)


def outline_polygons(points: np.ndarray, triangles: np.ndarray) -> list:
    """The region a triangle mesh covers, as shapely polygons (holes as interiors).

    The boundary edges (those of one triangle only) are polygonised; of the faces that
    gives, those whose interior point lies in a triangle of the mesh are kept (a hole's own
    face is not).  Used to count a metric over the mesh's domain with
    :func:`anisomesh.metric.expected_count`.
    """
    from shapely.geometry import LineString
    from shapely.ops import polygonize
    tri = np.asarray(triangles, dtype=np.int64)[:, :3]
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    uniq, count = np.unique(edges, axis=0, return_counts=True)
    boundary = uniq[count == 1]
    faces = list(polygonize([LineString(points[e]) for e in boundary]))
    if not faces:
        return []
    probe = np.asarray([f.representative_point().coords[0] for f in faces])
    inside = MeshLocator(points, tri).locate(probe)[0] >= 0
    return [f for f, keep in zip(faces, inside) if keep]
