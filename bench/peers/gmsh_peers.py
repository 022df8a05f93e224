"""Gmsh peers: BAMG (``Mesh.Algorithm = 7``) with the metric as a tensor background view, and
Gmsh's default 2-D algorithm (Frontal-Delaunay, 6) with the metric's smallest size as a scalar
background view.

Geometry goes through the OpenCASCADE kernel: straight pieces as lines, curved pieces as
interpolating splines through 96 samples of the exact curve (Gmsh cannot evaluate our
curves; the boundary deviation this leaves is measured and reported).  The views are
list-based (``TT`` / ``ST``) on an isotropic background triangulation whose local size is the
metric's smallest size times ``BG_FACTOR``, capped at 1.5 M triangles.  Only
``gmsh.model.mesh.generate(2)`` is timed; building the geometry and the view is reported as
setup time.  Gmsh runs single-threaded.
"""
from __future__ import annotations

import time
from typing import Dict, Tuple

import numpy as np

from ..problem import Problem, smallest_size
from ..sizing import background_mesh

BG_FACTOR = 2.0
SPLINE_SAMPLES = 96


def _straight(piece) -> bool:
    t = np.linspace(piece.ta, piece.tb, 9)
    xy = piece.points(t)
    a, b = xy[0], xy[-1]
    d = b - a
    n = np.hypot(*d)
    off = np.abs((xy[:, 0] - a[0]) * d[1] - (xy[:, 1] - a[1]) * d[0]) / max(n, 1e-300)
    return bool(off.max() <= 1e-12 * max(n, 1e-300))


def _geometry(gmsh, prob: Problem) -> None:
    occ = gmsh.model.occ
    vtag = [occ.addPoint(float(x), float(y), 0.0) for x, y in prob.vertices]
    ctag = []
    for p in prob.pieces:
        a, b = vtag[p.va], vtag[p.vb]
        if _straight(p):
            ctag.append(occ.addLine(a, b))
            continue
        inner = p.points(np.linspace(p.ta, p.tb, SPLINE_SAMPLES + 1)[1:-1])
        ids = [a] + [occ.addPoint(float(x), float(y), 0.0) for x, y in inner] + [b]
        ctag.append(occ.addSpline(ids))
    surf = []
    for region in prob.loops:
        wires = [occ.addCurveLoop([ctag[abs(k) - 1] for k in loop]) for loop in region]
        surf.append(occ.addPlaneSurface(wires))
    occ.synchronize()
    for k, r in prob.free_pieces:
        if r >= 0:
            gmsh.model.mesh.embed(1, [ctag[k]], 2, surf[r])


def _view_data(points: np.ndarray, tris: np.ndarray, values: np.ndarray) -> np.ndarray:
    """List-based view data: per triangle x(3), y(3), z(3), then the node values."""
    xy = points[tris]
    head = np.concatenate([xy[:, :, 0], xy[:, :, 1], np.zeros((len(tris), 3))], axis=1)
    vals = values[tris].reshape(len(tris), -1)
    return np.ascontiguousarray(np.concatenate([head, vals], axis=1).ravel())


def _start(gmsh, name: str) -> None:
    gmsh.initialize(interruptible=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.Verbosity", 1)
    gmsh.option.setNumber("General.NumThreads", 1)
    gmsh.model.add(name)
    gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)


def _result(gmsh) -> Tuple[np.ndarray, np.ndarray]:
    tags, coords, _ = gmsh.model.mesh.getNodes()
    pts = np.asarray(coords, dtype=float).reshape(-1, 3)[:, :2]
    index = np.full(int(np.max(tags)) + 1, -1, dtype=np.int64)
    index[np.asarray(tags, dtype=np.int64)] = np.arange(len(tags))
    etypes, _, enodes = gmsh.model.mesh.getElements(2)
    tri = np.vstack([index[np.asarray(n, dtype=np.int64)].reshape(-1, 3)
                     for t, n in zip(etypes, enodes) if t == 2])
    used = np.unique(tri)
    remap = np.full(len(pts), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return pts[used], remap[tri]


def _run(prob: Problem, metric, anisotropic: bool) -> Tuple[np.ndarray, np.ndarray, Dict]:
    import gmsh

    t0 = time.perf_counter()
    _start(gmsh, "bamg" if anisotropic else "frontal")
    try:
        _geometry(gmsh, prob)
        def h(xy):
            return BG_FACTOR * smallest_size(metric, xy)
        bp, bt = background_mesh(prob.bbox, h)
        view = gmsh.view.add("metric")
        if anisotropic:
            M = metric(bp)
            T = np.zeros((len(bp), 3, 3))
            T[:, :2, :2] = 0.5 * (M + np.transpose(M, (0, 2, 1)))
            T[:, 2, 2] = 1.0
            gmsh.view.addListData(view, "TT", len(bt), _view_data(bp, bt, T.reshape(len(bp), 9)))
            gmsh.option.setNumber("Mesh.Algorithm", 7)
            gmsh.option.setNumber("Mesh.AnisoMax", 1e6)
            gmsh.option.setNumber("Mesh.SmoothRatio", 3)
        else:
            gmsh.view.addListData(view, "ST", len(bt), _view_data(bp, bt, smallest_size(metric, bp)))
            gmsh.option.setNumber("Mesh.Algorithm", 6)
        field = gmsh.model.mesh.field.add("PostView")
        gmsh.model.mesh.field.setNumber(field, "ViewTag", view)
        gmsh.model.mesh.field.setAsBackgroundMesh(field)
        t1 = time.perf_counter()
        gmsh.model.mesh.generate(2)
        t2 = time.perf_counter()
        pts, tri = _result(gmsh)
    finally:
        gmsh.finalize()
    return pts, tri, {"setup_s": t1 - t0, "mesh_s": t2 - t1, "background_triangles": int(len(bt))}


def run_bamg(prob: Problem, metric, raw_metric=None, domain=None) -> Tuple[np.ndarray, np.ndarray, Dict]:
    """Gmsh BAMG on ``metric`` (the graded metric of the case)."""
    return _run(prob, metric, anisotropic=True)


def run_gmsh_default(prob: Problem, metric, raw_metric=None, domain=None) -> Tuple[np.ndarray, np.ndarray, Dict]:
    """Gmsh Frontal-Delaunay, isotropic, at the metric's smallest size."""
    return _run(prob, metric, anisotropic=False)
