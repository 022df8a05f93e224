"""Mesh regions: a finer size on chosen curves and points, graded back to the base size.

FEM's Gmsh mesh region sets a size on chosen edges; done right, the size spreads no further
than the gradation bound needs.  :func:`region` asks for the isotropic size ``h`` on its curves
and points and ``h + ln(growth) d`` at distance ``d`` from the nearest of them
(:mod:`anisomesh.metric.growth`: the growth Borouchaki-Hecht-Frey gradation allows), so
``intersect(base, region(...))`` is the base metric once ``d >= (h_base - h) / ln(growth)``,
with no linear fade across the face.
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from ..errors import MetricError
from .fields import Metric
from .growth import growth_rate, isotropic
from .nearest import CurveProjector


class Region(Metric):
    """See :func:`region`."""

    def __init__(self, curves: Sequence, h: float, growth: Optional[float] = None, points: ArrayLike = ()):
        h = float(h)
        if not (np.isfinite(h) and h > 0.0):
            raise MetricError(f"region: h must be finite and > 0, got {h}")
        pts = np.asarray(points, float).reshape(-1, 2) if len(points) else np.empty((0, 2))
        if not np.isfinite(pts).all():
            raise MetricError("region: points must be finite")
        if not len(curves) and not len(pts):
            raise MetricError("region: needs at least one curve or point")
        self.curves, self.points, self.h = list(curves), pts, h
        self.rate = growth_rate(growth, "region")
        self.h_min, self.h_max = h, None
        self._projector = CurveProjector(self.curves, spacing=h) if self.curves else None
        self._tree = cKDTree(pts) if len(pts) else None

    def distance(self, pts: np.ndarray) -> np.ndarray:
        """Distance (length units) from each of ``pts`` to the nearest curve or point."""
        d = np.full(len(pts), np.inf)
        if self._projector is not None:
            d = self._projector.project(pts)[0]
        if self._tree is not None:
            d = np.minimum(d, self._tree.query(pts)[0])
        return d

    def _eval(self, pts: np.ndarray) -> np.ndarray:
        return isotropic(self.h + self.rate * self.distance(pts))

    def describe(self) -> str:
        return f"region of {len(self.curves)} curve(s) and {len(self.points)} point(s) h={self.h:g}"


def region(curves: Sequence, h: float, growth: Optional[float] = None, points: ArrayLike = ()) -> Region:
    """Isotropic size ``h`` (length units) on ``curves`` and ``points`` ``(k, 2)``, growing by
    ``ln(growth)`` per unit length away from them (``growth`` is the gradation factor; None:
    :data:`anisomesh.defaults.DEFAULT_GRADATION`, the engine's own bound).  Use it intersected
    with a base metric: ``intersect(base, region([edge], 0.5))``."""
    return Region(curves, h, growth, points)
