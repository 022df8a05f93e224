"""MMG2D 5.8 through mmgpy: anisotropic remeshing driven by the metric as a tensor solution.

MMG2D adapts an existing mesh, so the run starts from a constrained Delaunay triangulation
(Triangle, no interior points) of the boundary sampled on the exact curves at unit metric
length, then remeshes ``PASSES`` times, each time evaluating the metric at the current vertices
(the usual adaptation loop with a known metric; MMG interpolates the nodal tensors in between).
Boundary edges carry the piece id as reference; domain vertices are marked as corners.
Options: ``hausd`` 1e-3 of the domain size, ``hgrad`` = GRADATION (anisomesh's default gradation).
Everything from the initial triangulation on is timed.
"""
from __future__ import annotations

import time
from typing import Dict, Tuple

import numpy as np
import triangle
from scipy.spatial import cKDTree

from ..problem import Problem, smallest_size
from ..cases import GRADATION

PASSES = 3


def _tensor_field(metric, xy: np.ndarray) -> np.ndarray:
    M = metric(xy)
    return np.ascontiguousarray(np.stack([M[:, 0, 0], 0.5 * (M[:, 0, 1] + M[:, 1, 0]), M[:, 1, 1]], axis=1))


def run_mmg2d(prob: Problem, metric, raw_metric=None, domain=None) -> Tuple[np.ndarray, np.ndarray, Dict]:
    """MMG2D on ``metric`` (the graded metric of the case)."""
    import mmgpy

    t0 = time.perf_counter()
    verts, segs, owner = prob.pslg(lambda xy: smallest_size(metric, xy), tangent_metric=metric)
    pslg = {"vertices": verts, "segments": segs}
    if len(prob.holes):
        pslg["holes"] = prob.holes
    init = triangle.triangulate(pslg, "p")
    pts, tri = init["vertices"], init["triangles"]
    # Triangle keeps input vertices and segments unsplit without q/a; re-find segment owners.
    edges, refs = segs, owner + 1
    stats = []
    for _ in range(PASSES):
        m = mmgpy.MmgMesh2D()
        m.set_mesh_size(vertices=len(pts), triangles=len(tri), edges=len(edges))
        m.set_vertices(np.ascontiguousarray(pts, dtype=np.float64))
        m.set_triangles(np.ascontiguousarray(tri, dtype=np.int32))
        m.set_edges(np.ascontiguousarray(edges, dtype=np.int32), np.ascontiguousarray(refs, dtype=np.int32))
        d, idx = cKDTree(pts).query(prob.vertices)
        m.set_corners(np.ascontiguousarray(idx[d <= 1e-12 * prob.size], dtype=np.int32))
        m.set_field("tensor", _tensor_field(metric, pts))
        stats.append(m.remesh(hausd=1e-3 * prob.size, hgrad=GRADATION, verbose=-1))
        pts = np.asarray(m.get_vertices(), dtype=float)[:, :2]
        tri = np.asarray(m.get_triangles(), dtype=np.int64)
        edges, refs = m.get_edges_with_refs()
        edges = np.asarray(edges, dtype=np.int64)
    t1 = time.perf_counter()
    return pts, tri, {"mesh_s": t1 - t0, "setup_s": 0.0, "passes": PASSES}
