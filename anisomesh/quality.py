"""Triangle angles in the metric: the measure of the engine's ``min_angle`` guarantee.

A triangle's metric angle is the smallest of its three angles, each measured with the inner
product ``M(v)`` of each of its three vertices ``v`` (nine angles in all), as the engine's
refinement criterion measures it (:func:`anisomesh.voronoi.predicates.metric_angles`, the one
implementation shared by the engine, the FreeCAD object and the benchmark).
:func:`anisomesh.verify` keeps an independent implementation of its own, so that the check
does not trust the code it checks.  Measure in ``mesh.metric`` (the metric after clamping and
gradation): the guarantee holds there.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .voronoi.predicates import metric_angles


def triangle_metric_angles(points: ArrayLike, triangles: ArrayLike, vertex_metrics: ArrayLike) -> np.ndarray:
    """Per triangle, its smallest angle (degrees) measured in each of its vertices' metrics.

    ``points`` (N, 2), ``triangles`` (T, 3) indices, ``vertex_metrics`` (N, 2, 2): the metric
    at every point.  Returns (T,) degrees; a degenerate triangle gives 0 (or NaN where a
    metric is degenerate).
    """
    P = np.asarray(points, dtype=float)
    tri = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    M = np.asarray(vertex_metrics, dtype=float)
    if len(tri) == 0:
        return np.empty(0)
    return np.degrees(metric_angles(P[tri], M[tri]).min(axis=(1, 2)))
