"""``triangulation.*`` checks: orientation, degeneracy, duplicates, manifold edges, boundary
edges on curves, points, and the total and per-region area (docs/design.md section 4.2)."""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .report import Report, ids_tuple
from .topology import Topology

#: interior points per curve edge of the polygon that measures its chord error
CHORD_SAMPLES = 8


def check_triangulation(topo: Topology, mesh, domain, report: Report) -> None:
    """Every triangle counter-clockwise and non-degenerate (area > 1e-14 size^2), none repeated;
    edges in at most two triangles, in opposite directions; boundary edges are curve edges;
    every point used, none within 1e-12 size of another; areas match the domain's."""
    P, T, n = topo.P, topo.T, topo.n
    a, b, c = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]
    area = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    cen = (a + b + c) / 3.0
    tiny = 1e-14 * topo.size ** 2
    report.add_many("triangulation.orientation", area < -tiny,
                    lambda i: f"triangle {i} is clockwise (area {area[i]:.3g})", lambda i: cen[i],
                    lambda i: (i,))
    report.add_many("triangulation.degenerate", np.abs(area) <= tiny,
                    lambda i: f"triangle {i} is degenerate (area {area[i]:.3g})", lambda i: cen[i],
                    lambda i: (i,))
    # duplicate triangles and repeated vertices
    srt = np.sort(T, axis=1)
    report.add_many("triangulation.degenerate", (srt[:, 0] == srt[:, 1]) | (srt[:, 1] == srt[:, 2]),
                    lambda i: f"triangle {i} repeats a vertex", lambda i: cen[i], lambda i: (i,))
    _, first = np.unique(srt, axis=0, return_index=True)
    dup = np.ones(len(T), dtype=bool)
    dup[first] = False
    report.add_many("triangulation.duplicate", dup, lambda i: f"triangle {i} duplicates another one",
                    lambda i: cen[i], lambda i: (i,))
    # edges
    en, count, et = topo.edge_nodes, topo.edge_count, topo.edge_tri
    mid = 0.5 * (P[en[:, 0]] + P[en[:, 1]])
    report.add_many("triangulation.manifold", count > 2,
                    lambda i: f"edge {ids_tuple(en[i])} is in {count[i]} triangles",
                    lambda i: mid[i], lambda i: tuple(en[i]))
    report.add_many("triangulation.manifold", topo.edge_same_direction & ~(count > 2),
                    lambda i: f"edge {ids_tuple(en[i])} has the same orientation in both "
                              f"triangles {ids_tuple(et[i])} (overlap or flipped triangle)",
                    lambda i: mid[i], lambda i: tuple(et[i]))
    # boundary edges must be curve edges
    boundary = count == 1
    on_curve = np.isin(topo.edge_key, topo.curve_key)
    report.add_many("triangulation.boundary", boundary & ~on_curve,
                    lambda i: f"boundary edge {ids_tuple(en[i])} of the triangulation is not a "
                              "curve edge (hole or gap)", lambda i: mid[i], lambda i: tuple(en[i]))
    # points
    used = np.zeros(n, dtype=bool)
    used[T.ravel()] = True
    report.add_many("triangulation.points", ~used, lambda i: f"point {i} is in no triangle",
                    lambda i: P[i], lambda i: (i,))
    pairs = cKDTree(P).query_pairs(1e-12 * topo.size, output_type="ndarray")
    report.add_many("triangulation.points", np.ones(len(pairs), dtype=bool),
                    lambda i: f"points {ids_tuple(pairs[i])} coincide", lambda i: P[pairs[i][0]],
                    lambda i: tuple(pairs[i]))
    # area, total and per region: every curve edge's chord error counts for the regions on
    # its sides (an interior curve bounds two regions), the boundary ones for the total
    chord = _chord_areas(topo, domain, on_curve)
    on_boundary = np.isin(topo.curve_key, topo.edge_key[boundary & on_curve])
    _check_areas(topo, mesh, domain, report, area, chord, on_boundary)


def _chord_areas(topo: Topology, domain, curve_edge: np.ndarray) -> np.ndarray:
    """Area between each curve edge and its chord (sampled polygon), per curve edge, for
    the triangulation edges selected by ``curve_edge``."""
    E, EC, EP = topo.E, topo.EC, topo.EP
    out = np.zeros(len(E))
    sel = np.isin(topo.curve_key, topo.edge_key[curve_edge])
    s = (np.arange(1, CHORD_SAMPLES + 1) / (CHORD_SAMPLES + 1))
    for c in np.unique(EC[sel]):
        k = np.flatnonzero(sel & (EC == c))
        t = EP[k, :1] + (EP[k, 1:] - EP[k, :1]) * s
        z = np.asarray(domain.curves[int(c)].point(t.ravel()), dtype=float).reshape(len(k), -1, 2)
        poly = np.concatenate([topo.P[E[k, 0]][:, None], z, topo.P[E[k, 1]][:, None]], axis=1)
        x, y = poly[..., 0], poly[..., 1]
        out[k] = 0.5 * np.abs(np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1))
    return out


def _check_areas(topo: Topology, mesh, domain, report: Report, area: np.ndarray, chord: np.ndarray,
                 on_boundary: np.ndarray) -> None:
    """Total area against ``domain.area`` and each region's against ``domain.region_area``,
    within 1.5 times the chord error of the curve edges involved plus round-off."""
    d = domain
    total = float(area.sum())
    tol = 1.5 * float(chord[on_boundary].sum()) + 1e-9 * abs(float(d.area)) + 1e-12 * topo.size ** 2
    report.figures["area"] = total
    report.figures["area_domain"] = float(d.area)
    if not abs(total - float(d.area)) <= tol:
        report.add("triangulation.area", f"triangles cover {total:.12g}, the domain has {float(d.area):.12g} "
                                         f"(tolerance {tol:.3g} from the chord error)")
    R = len(d.regions)
    regions = np.asarray(mesh.regions).reshape(-1)
    if regions.shape != (len(topo.T),) or (len(regions) and (regions.min() < 0 or regions.max() >= R)):
        report.add("triangulation.regions", f"regions must give each triangle an id in [0, {R})")
        return
    region_area = np.asarray(getattr(d, "region_area", [r.area for r in d.regions]), dtype=float)
    got = np.bincount(regions, weights=area, minlength=R)
    # chord error of the curve edges bounding each region (either side: a generous bound)
    reg_tol = np.full(R, 1e-9 * abs(float(d.area)) + 1e-12 * topo.size ** 2)
    if len(topo.E):
        ek = np.searchsorted(topo.edge_key, topo.curve_key)
        ek = np.clip(ek, 0, len(topo.edge_key) - 1)
        found = topo.edge_key[ek] == topo.curve_key
        for side in (0, 1):
            t = topo.edge_tri[ek, side]
            has = found & (t >= 0)
            np.add.at(reg_tol, regions[t[has]], 1.5 * chord[has])
    report.add_many("triangulation.regions", ~(np.abs(got - region_area) <= reg_tol),
                    lambda i: f"region {i}: triangles cover {got[i]:.12g}, the region has {region_area[i]:.12g}",
                    lambda i: None, lambda i: (i,))
