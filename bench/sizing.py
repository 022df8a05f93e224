"""Isotropic size-driven triangulation with Triangle: the Triangle peer and the background meshes.

Triangle takes a maximum area per triangle, not a size field, so the field is imposed by
refinement passes: triangulate, give every triangle the area ``sqrt(3)/4 * h(centroid)^2`` of an
equilateral triangle of the local size, refine with ``-r -a``, until no triangle exceeds
``slack`` times its target (or ``passes`` run out).  ``h`` is a callable on (N, 2) points.
"""
from __future__ import annotations

from typing import Callable, Dict, Optional

import numpy as np
import triangle

SQ3_4 = np.sqrt(3.0) / 4.0


def refine_to_size(pslg: Dict[str, np.ndarray], h: Callable[[np.ndarray], np.ndarray],
                   min_angle: float = 20.0, slack: float = 1.5, passes: int = 12,
                   max_triangles: Optional[int] = None) -> Dict[str, np.ndarray]:
    """Quality triangulation of ``pslg`` (Triangle's dict: vertices, segments, holes) sized by ``h``.

    Returns Triangle's output dict (``vertices``, ``triangles``, ``segments``...).  The refinement
    stops early when the next pass would exceed ``max_triangles`` (a safety bound for the
    background meshes), so the result is then coarser than ``h`` asks.
    """
    q = f"q{min_angle:g}"
    area0 = float(np.max(h(np.asarray(pslg["vertices"], dtype=float)))) ** 2 * SQ3_4
    mesh = triangle.triangulate(pslg, f"p{q}a{area0:.17g}")
    for _ in range(passes):
        pts, tri = mesh["vertices"], mesh["triangles"]
        cen = pts[tri].mean(axis=1)
        target = SQ3_4 * h(cen) ** 2
        area = _areas(pts, tri)
        over = area > slack * target
        if not over.any():
            break
        if max_triangles is not None and len(tri) + 2 * int(np.sum(area[over] / target[over])) > max_triangles:
            break
        src = dict(mesh)
        src["triangle_max_area"] = np.where(over, target, -1.0)
        mesh = triangle.triangulate(src, f"rp{q}a")
    return mesh


def _areas(pts: np.ndarray, tri: np.ndarray) -> np.ndarray:
    a, b, c = pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]]
    return 0.5 * np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def background_mesh(bbox, h: Callable[[np.ndarray], np.ndarray], max_triangles: int = 1_500_000):
    """Triangulation of ``bbox`` (padded by 2%) sized by ``h``: carrier of the Gmsh views.

    Returns ``(points (N,2), triangles (M,3))``.
    """
    x0, y0, x1, y1 = bbox
    pad = 0.02 * max(x1 - x0, y1 - y0)
    v = np.array([[x0 - pad, y0 - pad], [x1 + pad, y0 - pad], [x1 + pad, y1 + pad], [x0 - pad, y1 + pad]])
    seg = np.array([[0, 1], [1, 2], [2, 3], [3, 0]], dtype=np.int32)
    out = refine_to_size({"vertices": v, "segments": seg}, h, min_angle=28.0, slack=1.3,
                         max_triangles=max_triangles)
    return out["vertices"], out["triangles"]
