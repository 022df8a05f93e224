"""The smallest triangle angle as measured in the metric of the triangle's own vertices.

This is the quality figure the document object shows (``MinMetricAngle``): for every triangle
and every one of its three vertices ``v``, the three angles are measured with the inner product
``M(v)``; the result is the minimum over all of them, in degrees.  Exempt triangles (small
input angles between curves, ``Mesh.exempt``) are left out.  Pass ``mesh.metric``, the metric
after clamping and gradation: the engine's ``min_angle`` guarantee (and :func:`anisomesh.verify`)
holds in it, not in the metric the settings describe (with a boundary layer the two can differ
by a factor of two in angle).
"""
from __future__ import annotations

import numpy as np

from ..mesh import Mesh


def min_metric_angle(mesh: Mesh, metric) -> float:
    """Minimum angle (degrees) of the non-exempt triangles of ``mesh``; ``nan`` if there are none."""
    tri = np.asarray(mesh.triangles, dtype=np.int64)
    if len(tri) == 0:
        return float("nan")
    keep = ~np.asarray(mesh.exempt, dtype=bool) if len(mesh.exempt) == len(tri) else np.ones(len(tri), bool)
    tri = tri[keep]
    if len(tri) == 0:
        return float("nan")
    P = np.asarray(mesh.points, dtype=float)
    M = np.asarray(metric(P), dtype=float)[tri]          # (T, 3, 2, 2): metric of each vertex
    corners = P[tri]                                     # (T, 3, 2)
    best = np.full(len(tri), np.inf)
    for i in range(3):
        a, b, c = corners[:, i], corners[:, (i + 1) % 3], corners[:, (i + 2) % 3]
        u, w = b - a, c - a
        for k in range(3):
            Mk = M[:, k]
            uw = np.einsum("ni,nij,nj->n", u, Mk, w)
            uu = np.einsum("ni,nij,nj->n", u, Mk, u)
            ww = np.einsum("ni,nij,nj->n", w, Mk, w)
            cos = np.clip(uw / np.sqrt(uu * ww), -1.0, 1.0)
            best = np.minimum(best, np.degrees(np.arccos(cos)))
    return float(best.min())
