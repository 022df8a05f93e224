"""The shared topology of one :func:`~anisomesh.verify.verify` call, built once.

:func:`build_topology` runs the input checks (``input.mesh``, ``input.metric``) and, when they
pass, returns a :class:`Topology`: the validated mesh arrays, the metric at the nodes and the
tables every check reads (unique edges and their triangles, the keys of the curve edges, the
mesh node of each domain vertex).  Its arrays are read-only copies, so no check can change
what another one sees.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
from scipy.spatial import cKDTree

from .report import Report
from .tensors import smallest_eigenvalue


@dataclass(frozen=True)
class Options:
    """What the caller asked for: ``min_angle`` (degrees) and whether to run the Delaunay checks."""

    min_angle: float = 20.0
    check_delaunay: bool = True


@dataclass(frozen=True)
class Topology:
    """Validated arrays and the tables derived from them (all read-only).

    ``P`` (N, 2) points, ``T`` (T, 3) triangles, ``M`` (N, 2, 2) symmetrised metric at the
    points; curve edges ``E`` (E, 2) nodes, ``EC`` (E,) curve, ``EP`` (E, 2) parameters;
    ``size`` the domain's size.  Unique triangulation edges, sorted by ``edge_key``
    (``min * N + max`` of their nodes): ``edge_nodes`` (K, 2), ``edge_count`` (K,) triangles
    holding the edge, ``edge_tri`` (K, 2) the first two of them (-1 when none),
    ``edge_same_direction`` (K,) True when those two traverse it the same way (overlap or
    flip);
    ``curve_key`` (E,) the key of each curve edge.  ``vertex_node`` (V,) the mesh node of each
    domain vertex (-1 when none is within ``1e-9 size``) and ``vertex_dist`` (V,) the distance
    to the nearest node.
    """

    P: np.ndarray
    T: np.ndarray
    M: np.ndarray
    E: np.ndarray
    EC: np.ndarray
    EP: np.ndarray
    size: float
    edge_key: np.ndarray
    edge_nodes: np.ndarray
    edge_count: np.ndarray
    edge_tri: np.ndarray
    edge_same_direction: np.ndarray
    curve_key: np.ndarray
    vertex_node: np.ndarray
    vertex_dist: np.ndarray

    @property
    def n(self) -> int:
        """Number of points."""
        return len(self.P)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a)                      # a copy: never freeze the caller's arrays
    a.flags.writeable = False
    return a


def build_topology(mesh, domain, metric, report: Report) -> Optional[Topology]:
    """Check shapes, index ranges, finiteness and the metric (SPD, symmetric within 1e-9) and
    build the :class:`Topology`; None (failures in ``report``) stops the other checks."""
    P = np.asarray(mesh.points, dtype=float)
    T = np.asarray(mesh.triangles)
    E, EC = np.asarray(mesh.edges), np.asarray(mesh.edge_curve)
    EP = np.asarray(mesh.edge_params, dtype=float)
    n = len(P)
    if P.ndim != 2 or P.shape[1] != 2 or not np.all(np.isfinite(P)):
        report.add("input.mesh", "points must be a finite (N, 2) array")
        return None
    if T.ndim != 2 or T.shape[1] != 3 or not np.issubdtype(T.dtype, np.integer) or len(T) == 0:
        report.add("input.mesh", "triangles must be a non-empty (M, 3) integer array")
        return None
    if T.min() < 0 or T.max() >= n:
        report.add("input.mesh", f"triangle indices out of range [0, {n})")
        return None
    T = T.astype(np.int64)
    if E.size and (E.ndim != 2 or E.shape[1] != 2 or EP.shape != E.shape
                   or EC.shape != (len(E),) or E.min() < 0 or E.max() >= n):
        report.add("input.mesh", "curve edges, edge_curve and edge_params must be (E, 2), (E,), (E, 2) "
                                 "with node indices in range")
        return None
    E = E.reshape(-1, 2).astype(np.int64)
    EC = EC.reshape(-1).astype(np.int64)
    EP = EP.reshape(-1, 2)
    if len(EC) and (EC.min() < 0 or EC.max() >= len(domain.curves)):
        report.add("input.mesh", "edge_curve refers to a curve the domain does not have")
        return None
    try:
        M = np.asarray(metric(P), dtype=float).reshape(n, 2, 2)
    except Exception as exc:                                         # noqa: BLE001
        report.add("input.metric", f"the metric failed on the mesh points: {exc}")
        return None
    bad = ~np.all(np.isfinite(M), axis=(1, 2))
    with np.errstate(invalid="ignore"):
        bad |= ~(np.abs(M[:, 0, 1] - M[:, 1, 0]) <= 1e-9 * np.abs(M).max(axis=(1, 2)))
        bad |= ~(smallest_eigenvalue(0.5 * (M + np.swapaxes(M, 1, 2))) > 0)
    if bad.any():
        report.add_many("input.metric", bad, lambda i: f"metric not SPD at node {i}",
                        lambda i: P[i], lambda i: (i,))
        return None
    M = 0.5 * (M + np.swapaxes(M, 1, 2))
    # unique edges of the triangulation: half-edge h belongs to triangle h // 3
    he = T[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    key = np.minimum(he[:, 0], he[:, 1]) * n + np.maximum(he[:, 0], he[:, 1])
    order = np.argsort(key, kind="stable")
    uniq, start, count = np.unique(key[order], return_index=True, return_counts=True)
    edge_tri = np.full((len(uniq), 2), -1, dtype=np.int64)
    edge_tri[:, 0] = order[start] // 3
    two = count >= 2
    edge_tri[two, 1] = order[start[two] + 1] // 3
    h0, h1 = order[start[two]], order[start[two] + 1]
    same = np.zeros(len(uniq), dtype=bool)
    same[two] = he[h0, 0] == he[h1, 0]
    size = float(domain.size)
    V = np.asarray(domain.vertices, dtype=float).reshape(-1, 2)
    vdist, vnode = cKDTree(P).query(V, k=1)
    vnode = np.where(vdist > 1e-9 * size, -1, vnode).astype(np.int64)
    return Topology(
        P=_frozen(P), T=_frozen(T), M=_frozen(M), E=_frozen(E), EC=_frozen(EC), EP=_frozen(EP),
        size=size, edge_key=_frozen(uniq), edge_nodes=_frozen(np.column_stack([uniq // n, uniq % n])),
        edge_count=_frozen(count), edge_tri=_frozen(edge_tri), edge_same_direction=_frozen(same),
        curve_key=_frozen(np.minimum(E[:, 0], E[:, 1]) * n + np.maximum(E[:, 0], E[:, 1])),
        vertex_node=_frozen(vnode), vertex_dist=_frozen(np.asarray(vdist, dtype=float)))

