"""``curves.*`` checks of conformity: nodes on the exact curves, curve edges in the
triangulation, contiguous chains over each curve's range, domain vertices as nodes
(docs/design.md section 4.2).  Encroachment is :mod:`.encroachment`."""
from __future__ import annotations

from typing import Tuple

import numpy as np

from .report import Report, ids_tuple
from .topology import Topology


def check_curves(topo: Topology, domain, report: Report) -> None:
    """Nodes within 1e-9 size of ``curve.point(edge_params)``; curve edges are mesh edges;
    chains and domain vertices (:func:`_check_chains`, :func:`_check_vertices`)."""
    P, E, EC, EP = topo.P, topo.E, topo.EC, topo.EP
    tol = 1e-9 * topo.size
    worst = 0.0
    for c in np.unique(EC):
        k = np.flatnonzero(EC == c)
        z = np.asarray(domain.curves[int(c)].point(EP[k].ravel()), dtype=float).reshape(-1, 2, 2)
        dist = np.hypot(*(P[E[k]] - z).transpose(2, 0, 1))            # (len(k), 2)
        worst = max(worst, float(dist.max()))
        bad = np.any(dist > tol, axis=1)
        report.add_many("curves.on_curve", bad,
                        lambda i: f"curve edge {k[i]} of curve {c}: node off the curve by "
                                  f"{dist[i].max():.3g} (tolerance {tol:.3g})",
                        lambda i: P[E[k[i], int(np.argmax(dist[i]))]], lambda i: tuple(E[k[i]]))
    report.figures["curve_node_max_distance"] = worst
    missing = ~np.isin(topo.curve_key, topo.edge_key)
    report.add_many("curves.edge", missing, lambda i: f"curve edge {ids_tuple(E[i])} (curve {EC[i]}) is not an "
                                                      "edge of the triangulation",
                    lambda i: 0.5 * (P[E[i, 0]] + P[E[i, 1]]), lambda i: tuple(E[i]))
    _check_chains(topo, domain, report)
    _check_vertices(topo, domain, report)


def _curve_range(domain, c: int) -> Tuple[float, float]:
    """Parameter range of curve c covered by its pieces (the whole curve if it has none)."""
    sel = np.asarray(domain.piece_curve) == c
    if sel.any():
        pt = np.asarray(domain.piece_t, dtype=float)[sel]
        return float(pt.min()), float(pt.max())
    curve = domain.curves[c]
    return float(curve.t0), float(curve.t1)


def _check_chains(topo: Topology, domain, report: Report) -> None:
    """Per curve, its edges sorted by parameter increase, join end to start and cover its range."""
    E, EC, EP, P = topo.E, topo.EC, topo.EP, topo.P
    for c in range(len(domain.curves)):
        k = np.flatnonzero(EC == c)
        lo, hi = _curve_range(domain, c)
        ptol = 1e-9 * max(1.0, abs(lo), abs(hi), hi - lo)
        if not len(k):
            report.add("curves.chain", f"curve {c} has no mesh edges", None, (c,))
            continue
        k = k[np.argsort(EP[k, 0], kind="stable")]
        p, e = EP[k], E[k]
        bad = ~(p[:, 1] > p[:, 0])
        report.add_many("curves.chain", bad, lambda i: f"curve {c}: edge {k[i]} has parameters "
                                                       f"{p[i, 0]:.12g} -> {p[i, 1]:.12g} (not increasing)",
                        lambda i: P[e[i, 0]], lambda i: tuple(e[i]))
        gap = ~(np.abs(p[1:, 0] - p[:-1, 1]) <= ptol) | (e[1:, 0] != e[:-1, 1])
        report.add_many("curves.chain", gap, lambda i: f"curve {c}: edges {k[i]} and {k[i + 1]} do not join "
                                                       f"(t {p[i, 1]:.12g} / {p[i + 1, 0]:.12g}, nodes "
                                                       f"{e[i, 1]} / {e[i + 1, 0]})",
                        lambda i: P[e[i, 1]], lambda i: (e[i, 1], e[i + 1, 0]))
        if not (abs(p[0, 0] - lo) <= ptol and abs(p[-1, 1] - hi) <= ptol):
            report.add("curves.chain", f"curve {c}: edges cover t in [{p[0, 0]:.12g}, {p[-1, 1]:.12g}], "
                                       f"the curve is [{lo:.12g}, {hi:.12g}]", P[e[0, 0]], (c,))


def _check_vertices(topo: Topology, domain, report: Report) -> None:
    """Every domain vertex is a mesh node, and the node at its pieces' end parameters."""
    V = np.asarray(domain.vertices, dtype=float).reshape(-1, 2)
    dist, vnode = topo.vertex_dist, topo.vertex_node
    report.add_many("curves.vertex", vnode < 0, lambda i: f"domain vertex {i} is not a mesh node "
                                                          f"(nearest node {dist[i]:.3g} away)",
                    lambda i: V[i], lambda i: (i,))
    # the chain of each curve passes through the vertex nodes at the pieces' ends
    E, EC, EP = topo.E, topo.EC, topo.EP
    for k, (c, (ta, tb), (va, vb)) in enumerate(zip(np.asarray(domain.piece_curve),
                                                    np.asarray(domain.piece_t, dtype=float),
                                                    np.asarray(domain.piece_vertices))):
        sel = np.flatnonzero(EC == c)
        if not len(sel):
            continue
        params = np.concatenate([EP[sel, 0], EP[sel, 1]])
        nodes = np.concatenate([E[sel, 0], E[sel, 1]])
        ptol = 1e-9 * max(1.0, abs(ta), abs(tb), tb - ta)
        for t, v in ((ta, va), (tb, vb)):
            at = np.flatnonzero(np.abs(params - t) <= ptol)
            if not len(at) or (vnode[v] >= 0 and not np.all(nodes[at] == vnode[v])):
                report.add("curves.vertex", f"piece {k} of curve {c}: no mesh node of domain vertex {v} at "
                                            f"t = {t:.12g}", V[v], (v,))
