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
from ..quality import triangle_metric_angles


def min_metric_angle(mesh: Mesh, metric) -> float:
    """Minimum angle (degrees) of the non-exempt triangles of ``mesh``; ``nan`` if there are none."""
    tri = np.asarray(mesh.triangles, dtype=np.int64)
    keep = ~np.asarray(mesh.exempt, dtype=bool) if len(mesh.exempt) == len(tri) else np.ones(len(tri), bool)
    tri = tri[keep]
    if len(tri) == 0:
        return float("nan")
    P = np.asarray(mesh.points, dtype=float)
    return float(triangle_metric_angles(P, tri, metric(P)).min())
