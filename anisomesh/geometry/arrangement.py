"""Faces of the planar arrangement of the curves, and which of them form the domain.

The curves' polylines (crossing-free, sharing exact end point coordinates) are polygonised
with shapely.  Domain rule: a face is inside the domain iff it lies inside an odd number of
the *outer boundaries* of the connected components of the curve graph (the exterior rings of
the union of the faces that each component bounds by itself).  So a loop inside a loop is a
hole, a loop inside a hole an island, and an open chain or chord inside a face is an internal
constraint with the same face (or two faces, for a chord) on both sides.

The face to the left/right of each curve comes from the faces' oriented rings: with exterior
rings counter-clockwise and holes clockwise, every ring edge has its face on the left, and
ring edges are the polylines' own segments (polygonize moves no coordinate).  A curve on no
face ring (a dangling chain, a bridge between loops) has the face containing it on both sides.
"""
from __future__ import annotations

from typing import Dict, List, Sequence, Tuple

import numpy as np
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.polygon import orient
from shapely.ops import polygonize, unary_union
from shapely.prepared import prep

from . import polyline as pl


def components(ends: np.ndarray, n_vertices: int) -> np.ndarray:
    """Connected component id (0..C-1, by lowest curve index) of each curve."""
    parent = np.arange(n_vertices)

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for a, b in ends:
        ra, rb = find(int(a)), find(int(b))
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    roots = [find(int(a)) for a, _ in ends]
    ids: Dict[int, int] = {}
    return np.array([ids.setdefault(r, len(ids)) for r in roots], dtype=np.int64)


def _edge_faces(faces: Sequence[Polygon]) -> Dict[Tuple[float, float, float, float], int]:
    """Directed ring edge ``(x0, y0, x1, y1)`` -> index of the face on its left."""
    table: Dict[Tuple[float, float, float, float], int] = {}
    for f, face in enumerate(faces):
        for ring in [face.exterior, *face.interiors]:
            xy = np.asarray(ring.coords)
            for (x0, y0), (x1, y1) in zip(xy[:-1], xy[1:]):
                table[(x0, y0, x1, y1)] = f
    return table


def _side_faces(poly: pl.Polyline, table) -> Tuple[int, int]:
    """Faces left and right of a curve (-1: none), from the first segments that border one."""
    left = right = -1
    for (x0, y0), (x1, y1) in zip(poly.xy[:-1], poly.xy[1:]):
        if left < 0:
            left = table.get((x0, y0, x1, y1), -1)
        if right < 0:
            right = table.get((x1, y1, x0, y0), -1)
        if left >= 0 and right >= 0:
            break
    return left, right


def faces(polys: List[pl.Polyline], ends: np.ndarray, n_vertices: int):
    """Faces of the arrangement, in a deterministic order, with the domain rule applied.

    Returns ``(regions, curve_left, curve_right)``: the in-domain faces (shapely Polygons,
    exterior CCW) ordered by the lowest curve bordering them (its left side first), and per
    curve the region id on its left/right (-1 outside the domain).
    """
    lines = [LineString(p.xy) for p in polys]
    all_faces = [orient(f, 1.0) for f in polygonize(lines)]
    table = _edge_faces(all_faces)
    sides = np.array([_side_faces(p, table) for p in polys], dtype=np.int64).reshape(-1, 2)
    # curves bordering no face ring (dangling chains, bridges): the face around them
    loose = np.nonzero(np.all(sides < 0, axis=1))[0]
    if len(loose):
        prepared = [prep(f) for f in all_faces]
        for k in loose:
            xy = polys[k].xy
            m = len(xy) // 2
            mid = Point(*(0.5 * (xy[m - 1] + xy[m])))
            hit = [f for f, pf in enumerate(prepared) if pf.contains(mid)]
            if hit:
                sides[k] = hit[0]

    comp = components(ends, n_vertices)
    outers = []
    for c in range(int(comp.max()) + 1 if len(comp) else 0):
        own = list(polygonize([lines[k] for k in np.nonzero(comp == c)[0]]))
        if not own:
            continue
        union = unary_union(own)
        for part in getattr(union, "geoms", [union]):
            outers.append(prep(Polygon(part.exterior)))

    inside = np.zeros(len(all_faces), dtype=bool)
    for f, face in enumerate(all_faces):
        rp = face.representative_point()
        inside[f] = sum(1 for o in outers if o.contains(rp)) % 2 == 1

    # deterministic order: lowest bordering (curve, side) pair
    key = {}
    for k in range(len(polys)):
        for side in (0, 1):
            f = int(sides[k, side])
            if f >= 0 and f not in key:
                key[f] = (k, side)
    order = sorted((f for f in range(len(all_faces)) if inside[f]), key=lambda f: key.get(f, (len(polys), 0)))
    region_of = -np.ones(len(all_faces) + 1, dtype=np.int64)  # index -1 maps "no face" to -1
    for r, f in enumerate(order):
        region_of[f] = r
    regions = [all_faces[f] for f in order]
    return regions, region_of[sides[:, 0]], region_of[sides[:, 1]]


def contains_points(polygon, xy: np.ndarray) -> np.ndarray:
    """Which of the points ``xy`` (N, 2) lie strictly inside ``polygon`` (a shapely
    (Multi)Polygon), by shapely's vectorised test: ``contains_xy`` in shapely 2, its
    predecessor ``shapely.vectorized.contains`` in the shapely 1.8 of Debian's FreeCAD."""
    try:
        from shapely import contains_xy
    except ImportError:  # shapely < 2
        from shapely.vectorized import contains as contains_xy
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    return np.asarray(contains_xy(polygon, xy[:, 0], xy[:, 1]), dtype=bool)
