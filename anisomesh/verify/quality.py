"""``quality.*`` checks (metric angles, exemptions, the small-corner floor) and the edge
figures (docs/design.md sections 2.3, 4.2 and 4.3)."""
from __future__ import annotations

import math
from typing import Dict, List, Tuple

import numpy as np

from .report import Report, ids_tuple
from .tensors import d2, sqrt_spd, tau
from .topology import Options, Topology

#: an input angle below this (in the apex metric) makes the triangles at it exempt
SMALL_INPUT_ANGLE = math.radians(60.0)


def angles(P: np.ndarray, T: np.ndarray, metrics: np.ndarray) -> np.ndarray:
    """Angles (T, 3 metrics, 3 vertices) in degrees; metrics (T, K, 2, 2)."""
    X = P[T]                                                  # (T, 3, 2)
    u = np.roll(X, -1, axis=1) - X                                      # to the next vertex
    w = np.roll(X, 1, axis=1) - X                                       # to the previous one
    uMw = np.einsum("tvi,tkij,tvj->tkv", u, metrics, w)
    uMu = np.einsum("tvi,tkij,tvj->tkv", u, metrics, u)
    wMw = np.einsum("tvi,tkij,tvj->tkv", w, metrics, w)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = uMw / np.sqrt(uMu * wMw)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))

def small_input_angles(domain, metric) -> List[Tuple[int, int, int, float]]:
    """Small input angles: those small in the apex metric plus the domain's (Euclidean).

    Each sector between consecutive pieces at a vertex, inside the domain, measured
    between the tangents mapped by the apex's F (an orientation-preserving linear map, so
    the sectors keep their order and side).  A sector small in the metric carries its metric
    angle, the phi of the small-corner floor (docs/design.md section 2.3), also when it is
    small in Euclidean terms too; a sector small only in Euclidean terms is exempt as well
    (more lenient than the engine) and carries its Euclidean angle.
    """
    d = domain
    euclid = [tuple(s)[:4] for s in getattr(d, "small_angles", [])]
    pc, pt, pv = np.asarray(d.piece_curve), np.asarray(d.piece_t, dtype=float), np.asarray(d.piece_vertices)
    left, right = np.asarray(d.piece_left_region), np.asarray(d.piece_right_region)
    if not len(pc):
        return euclid
    out: List[Tuple[int, int, int, float]] = []
    V = np.asarray(d.vertices, dtype=float).reshape(-1, 2)
    verts = np.unique(pv)
    F = sqrt_spd(np.asarray(metric(V[verts]), dtype=float).reshape(-1, 2, 2))
    Fof = {int(v): F[i] for i, v in enumerate(verts)}
    rays: Dict[int, List[Tuple[float, int, int]]] = {}
    for k in range(len(pc)):
        c = d.curves[int(pc[k])]
        ta, tb = pt[k]
        span = tb - ta
        for at_start, v, region in ((True, int(pv[k, 0]), int(left[k])), (False, int(pv[k, 1]), int(right[k]))):
            for frac in (0.0, 1e-9, 1e-6, 1e-3):          # step inside at a vanishing derivative
                t = ta + frac * span if at_start else tb - frac * span
                g = np.asarray(c.derivative(t), dtype=float) * (1.0 if at_start else -1.0)
                if np.hypot(*g) > 0:
                    break
            g = Fof[v] @ g
            rays.setdefault(v, []).append((math.atan2(g[1], g[0]), k, region))
    for v, fan in rays.items():
        if len(fan) < 2:
            continue
        fan.sort()
        for i, (th_a, ka, region) in enumerate(fan):
            th_b, kb, _ = fan[(i + 1) % len(fan)]
            ang = (th_b - th_a) % (2 * math.pi)
            if region >= 0 and ang < SMALL_INPUT_ANGLE:
                out.append((v, ka, kb, ang))
    seen = {(s[0], s[1], s[2]) for s in out}
    return out + [s for s in euclid if (s[0], s[1], s[2]) not in seen]

def check_quality(topo: Topology, mesh, domain, metric, options: Options, report: Report) -> None:
    """``quality.angle``: every angle in each of the three vertex metrics reaches ``min_angle``
    unless exempt (small input angles, docs/design.md section 2.3); ``quality.floor``: exempt
    triangles still reach asin((sqrt 3 / 2) sin(phi / 2)); the angle figures."""
    T, M, P = topo.T, topo.M, topo.P
    min_angle = options.min_angle
    ang = angles(P, T, M[T])                                            # (T, 3, 3)
    poor_at = np.any(ang < min_angle - 1e-9, axis=1)               # (T, 3) by vertex
    small = small_input_angles(domain, metric)
    exempt_ok = np.zeros_like(poor_at)
    # the smallest input angle (radians, in the apex's metric) behind each exemption: an
    # exempt triangle may not go below the floor of Delaunay refinement with concentric
    # shells, asin((sqrt 3 / 2) sin(phi / 2)) (docs/design.md section 2)
    phi = np.full(len(T), np.inf)
    if small:
        d = domain
        vnode = topo.vertex_node
        apex_phi: Dict[int, float] = {}
        for s in small:
            if vnode[s[0]] >= 0:
                a = int(vnode[s[0]])
                apex_phi[a] = min(apex_phi.get(a, np.inf), float(s[3]))
        apex = np.array(sorted(apex_phi), dtype=np.int64)
        exempt_ok |= np.isin(T, apex)
        for a, ang_a in apex_phi.items():
            at = (T == a).any(axis=1)
            phi[at] = np.minimum(phi[at], ang_a)
        pc = np.asarray(d.piece_curve)
        pair_phi: Dict[Tuple[int, int], float] = {}
        for s in small:
            key = ids_tuple(sorted((int(pc[s[1]]), int(pc[s[2]]))))
            if key[0] != key[1]:
                pair_phi[key] = min(pair_phi.get(key, np.inf), float(s[3]))
        n = len(P)
        for (c1, c2), ang_p in sorted(pair_phi.items()):
            on1 = np.zeros(n, dtype=bool)
            on2 = np.zeros(n, dtype=bool)
            on1[topo.E[topo.EC == c1].ravel()] = True
            on2[topo.E[topo.EC == c2].ravel()] = True
            for i in range(3):
                x, y = T[:, (i + 1) % 3], T[:, (i + 2) % 3]
                spans = (on1[x] & on2[y]) | (on2[x] & on1[y])
                exempt_ok[:, i] |= spans
                phi[spans] = np.minimum(phi[spans], ang_p)
    poor = poor_at.any(axis=1)
    exempt = poor & ~np.any(poor_at & ~exempt_ok, axis=1)
    fail = poor & ~exempt
    tmin = np.nanmin(ang, axis=(1, 2))
    cen = P[T].mean(axis=1)
    report.add_many("quality.angle", fail,
                 lambda i: f"triangle {i} {ids_tuple(T[i])}: angle {tmin[i]:.3f} deg < {min_angle} deg",
                 lambda i: cen[i], lambda i: (i,))
    floor = np.degrees(np.arcsin(0.5 * math.sqrt(3.0) * np.sin(0.5 * np.minimum(phi, np.pi))))
    below = exempt & (tmin < floor - 1e-9)
    report.add_many("quality.floor", below,
                 lambda i: (f"exempt triangle {i} {ids_tuple(T[i])}: angle {tmin[i]:.3f} deg below the "
                            f"small-corner floor {floor[i]:.3f} deg (input angle "
                            f"{math.degrees(phi[i]):.2f} deg)"),
                 lambda i: cen[i], lambda i: (i,))
    f = report.figures
    f["exempt"] = int(exempt.sum())
    if exempt.any():
        f["exempt_angle_min"] = float(tmin[exempt].min())
        f["exempt_floor_margin"] = float((tmin - floor)[exempt].min())
    f["mesh_exempt"] = int(np.count_nonzero(np.asarray(mesh.exempt))) \
        if np.size(mesh.exempt) else 0
    f["small_input_angles"] = len(small)
    pick = tmin[~exempt]
    if len(pick):
        f["angle_min"] = float(pick.min())
        f["angle_p1"] = float(np.percentile(pick, 1))
        f["angle_mean"] = float(pick.mean())
    Mc = np.asarray(metric(cen), dtype=float).reshape(-1, 1, 2, 2)
    cang = np.nanmin(angles(P, T, Mc), axis=(1, 2))[~exempt]
    if len(cang):
        f["centroid_angle_min"] = float(cang.min())

def edge_figures(topo: Topology, report: Report) -> None:
    """Metric edge lengths (average of the endpoint tensors) and relative distortion."""
    P, M = topo.P, topo.M
    a, b = topo.edge_nodes[:, 0], topo.edge_nodes[:, 1]
    v = P[b] - P[a]
    length = np.sqrt(d2(v, 0.0, 0.5 * (M[a] + M[b])))
    f = report.figures
    f["edges"] = int(len(length))
    f["edge_length_mean"] = float(length.mean())
    f["edge_length_p5"] = float(np.percentile(length, 5))
    f["edge_length_p95"] = float(np.percentile(length, 95))
    f["edge_length_share"] = float(np.mean((length >= 1 / math.sqrt(2)) & (length <= math.sqrt(2))))
    f["tau_max"] = float(tau(M[a], M[b]).max())
