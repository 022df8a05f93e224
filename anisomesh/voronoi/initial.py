"""The initial phase of a run: the sites before refinement and their first dual.

Curve sites about one metric unit apart at exact curve parameters, a frame of sites around
the domain, the Delaunay triangulation in coordinates mapped by the log-mean metric, and the
metric-unit optimisation of the interior seeds (docs/design.md sections 3.3-3.5).  Interior
seeding itself is :mod:`.seeding`; curve recovery, which needs the refiner's splits, is
:meth:`.Refiner.recover_curves`.
"""
from __future__ import annotations

from typing import Callable, Dict, List, Optional, Tuple

import numpy as np
from scipy.spatial import Delaunay

from ..geometry import ops
from ..metric.tensors import deformation, exp_tensor, log_tensor
from .curve_edges import CurveEdge
from .optimise import FIXED, FRAME, SEED, SeedOptimiser, Sites
from .seeding import region_of
from .triangulation import DualTriangulation, canonical_rows, orient_rows

#: relative accuracy of the metric length of each curve piece that places the curve sites.
#: The sites need parts of about ``curve_length`` metric units, not their exact equality: at
#: ``split_pieces_by_metric_length``'s default of 1e-9 its adaptive panels halved some 20
#: times about every kink of a graded field (log-linear between grid nodes), 99k of the 132k
#: metric evaluations of the boundary_layer_hole bench case and a third of its run; at 1e-4,
#: 7k, with the same triangle counts on the 11 reference cases but shock_fine (59,426 ->
#: 59,428)
CURVE_SITE_RTOL = 1e-4


def curve_sites(domain, metric, curve_length: float) -> Tuple[np.ndarray, List[int], List[float], List[CurveEdge]]:
    """The PRCG vertices, then the sites splitting each piece into parts of ``curve_length``
    metric units (``ops.split_pieces_by_metric_length`` to :data:`CURVE_SITE_RTOL`, exact
    parameters on the curves).

    Returns the positions, each site's curve and parameter (the Domain's ``vertex_curve`` and
    ``vertex_param`` for the vertices), and the curve edges between consecutive sites of
    each piece.
    """
    d = domain
    pts = [np.asarray(d.vertices, dtype=float)]
    site_curve = [int(c) for c in d.vertex_curve]
    site_param = [float(t) for t in d.vertex_param]
    n = len(d.vertices)
    edges = []
    split = ops.split_pieces_by_metric_length(
        [(d.curves[int(c)], float(t[0]), float(t[1])) for c, t in zip(d.piece_curve, d.piece_t)], metric,
        curve_length, rtol=CURVE_SITE_RTOL)
    for k in range(len(d.piece_curve)):
        c = int(d.piece_curve[k])
        ta, tb = (float(x) for x in d.piece_t[k])
        va, vb = (int(x) for x in d.piece_vertices[k])
        curve = d.curves[c]
        params = np.asarray(split[k])
        inner = params[1:-1]
        ids = [va]
        if len(inner):
            pts.append(np.asarray(curve.point(inner), dtype=float).reshape(-1, 2))
            ids += list(range(n, n + len(inner)))
            site_curve += [c] * len(inner)
            site_param += [float(t) for t in inner]
            n += len(inner)
        ids.append(vb)
        tp = [ta] + [float(t) for t in inner] + [tb]
        for i in range(len(ids) - 1):
            edges.append(CurveEdge(c, k, ids[i], ids[i + 1], tp[i], tp[i + 1]))
    return np.vstack(pts), site_curve, site_param, edges


def frame_sites(bbox: Tuple[float, float, float, float], M: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Eight sites on a box half the larger side of ``bbox`` beyond it, with the log-mean of
    the tensors ``M``: they keep every domain site off the convex hull, where collinear
    boundary sites would make flat hull triangles."""
    x0, y0, x1, y1 = bbox
    pad = 0.5 * max(x1 - x0, y1 - y0)
    fx, fy = np.meshgrid([x0 - pad, 0.5 * (x0 + x1), x1 + pad], [y0 - pad, 0.5 * (y0 + y1), y1 + pad])
    frame = np.column_stack([fx.ravel(), fy.ravel()])[[0, 1, 2, 3, 5, 6, 7, 8]]
    return frame, np.repeat(exp_tensor(log_tensor(M).mean(axis=0, keepdims=True)), len(frame), axis=0)


def initial_triangulation(P: np.ndarray, M: np.ndarray) -> DualTriangulation:
    """Delaunay triangulation in coordinates mapped by the log-mean metric of the sites.

    For a constant metric this already is the anisotropic Delaunay triangulation; for
    others it is a good candidate that flips then repair.
    """
    Mbar = exp_tensor(log_tensor(M).mean(axis=0, keepdims=True))
    Q = P @ deformation(Mbar)[0].T
    scale = max(np.ptp(Q[:, 0]), np.ptp(Q[:, 1]), 1e-300)
    dl = Delaunay((Q - Q.mean(axis=0)) / scale)
    tris = dl.simplices.astype(np.int64)
    a, b, c = P[tris[:, 0]], P[tris[:, 1]], P[tris[:, 2]]
    neg = orient_rows(a, b, c) < 0
    tris[neg] = tris[neg][:, [0, 2, 1]]
    # qhull's simplex order is no part of the triangulation: it moves when a coordinate
    # moves by one ulp (the Part-backed and the numpy curves put 4 of the lines-and-arcs
    # sketch's curve sites 1.8e-15 apart) and between qhull builds, and the seed
    # optimisation that follows depends on the triangle order (split rows, collapse
    # choices, summation order of the ODT points)
    tri = DualTriangulation(P, M, canonical_rows(tris))
    # Qhull merges sites closer than its precision allows (relative to the cloud: a 1e-7
    # boundary layer in a unit square, whose sites are 5e-8 of the mapped cloud apart);
    # they go in one by one, in site order, splitting the triangle or edge they lie in
    # (flips follow)
    dropped = dl.coplanar[:, [0, 2]]
    for v, near in dropped[np.argsort(dropped[:, 0], kind="stable")].tolist():
        tri.add_vertex(v, int(tri.vert_tri[near]))
    return tri


def optimise_seeds(tri: DualTriangulation, domain, metric: Callable[[np.ndarray], np.ndarray], n_fixed: int,
                   n_frame: int, guard: Optional[Tuple[np.ndarray, np.ndarray]], flip_rounds: int, cycles: int,
                   settle: int) -> Tuple[DualTriangulation, int, Dict[str, float]]:
    """Metric-unit optimisation of the interior seeds of ``tri`` (:mod:`.optimise`).

    The first ``n_fixed`` sites (PRCG and curve sites) and the last ``n_frame`` (the frame)
    stay; no seed may encroach a curve edge (come closer to a point of ``guard``, from
    :meth:`.CurveEdgeRegistry.guard_samples`, than its radius).  Returns the new
    triangulation (fixed sites first with their ids, then the seeds, then the frame), the
    number of seeds and the optimiser's statistics.
    """
    P, M = tri.P[: tri.n].copy(), tri.M[: tri.n].copy()
    kind = np.full(len(P), SEED, dtype=np.int8)
    kind[:n_fixed] = FIXED
    kind[len(P) - n_frame:] = FRAME
    region = np.full(len(P), -1, dtype=np.int64)
    region[kind == SEED] = region_of(domain, P[kind == SEED])
    opt = SeedOptimiser(domain, metric, flip_rounds, guard)
    s = opt.run(Sites(P, M, kind, region, tri.T[tri.live_ids()]), cycles, settle)
    return DualTriangulation(s.P, s.M, s.T), int(np.count_nonzero(s.kind == SEED)), dict(opt.stats)
