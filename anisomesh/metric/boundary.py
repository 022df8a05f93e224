"""Boundary-layer metric: thin cells along curves, growing geometrically away from them.

At distance ``d`` from the nearest curve the size across the curve is
``h_n(d) = h_normal + (growth - 1) * d`` capped at ``h_tangent``: this is the thickness of
the k-th layer of a geometric stack whose layers grow by ``growth`` (layer k starts at
``d_k = h_normal (growth^k - 1)/(growth - 1)`` and has thickness ``h_normal growth^k =
h_normal + (growth - 1) d_k``).  The size along the curve is ``h_tangent``.  The direction
across is that from the nearest curve point to the query (smooth around convex corners), or
the curve normal on the curve itself.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import MetricError
from .fields import Metric
from .nearest import CurveProjector
from .tensors import sizes_to_tensor


class BoundaryLayer(Metric):
    """See :func:`boundary_layer`."""

    def __init__(self, curves: Sequence, h_normal: float, h_tangent: float, growth: float):
        h_normal, h_tangent, growth = float(h_normal), float(h_tangent), float(growth)
        if not (np.isfinite(h_normal) and h_normal > 0):
            raise MetricError(f"boundary_layer: h_normal must be > 0, got {h_normal}")
        if not (np.isfinite(h_tangent) and h_tangent > 0):
            raise MetricError(f"boundary_layer: h_tangent must be > 0, got {h_tangent}")
        if not (np.isfinite(growth) and growth >= 1.0):
            raise MetricError(f"boundary_layer: growth must be >= 1, got {growth}")
        if not len(curves):
            raise MetricError("boundary_layer: needs at least one curve")
        self.curves = list(curves)
        self.h_normal, self.h_tangent, self.growth = h_normal, h_tangent, growth
        self.h_min, self.h_max = min(h_normal, h_tangent), h_tangent
        self._projector = CurveProjector(self.curves, spacing=min(h_tangent, 10.0 * h_normal))

    def normal_size(self, d: np.ndarray) -> np.ndarray:
        """``h_n(d)``: size across the curves at distance ``d`` (capped at ``h_tangent``)."""
        return np.minimum(self.h_normal + (self.growth - 1.0) * d, self.h_tangent)

    def _eval(self, pts: np.ndarray) -> np.ndarray:
        d, foot, tan, _ = self._projector.project(pts)
        off = pts - foot
        scale = max(self.h_normal, 1e-300)
        on_curve = d <= 1e-6 * scale
        # tangent direction: perpendicular to (query - foot), or the curve tangent on the curve
        tx = np.where(on_curve, tan[:, 0], -off[:, 1])
        ty = np.where(on_curve, tan[:, 1], off[:, 0])
        angle = np.arctan2(ty, tx)
        hn = self.normal_size(d)
        return sizes_to_tensor(np.full(len(pts), self.h_tangent), hn, angle)

    def describe(self) -> str:
        return (f"boundary_layer on {len(self.curves)} curve(s) h_normal={self.h_normal:g} "
                f"h_tangent={self.h_tangent:g} growth={self.growth:g}")


def boundary_layer(curves: Sequence, h_normal: float, h_tangent: float, growth: float) -> BoundaryLayer:
    """Metric refined across ``curves``: normal size ``h_normal + (growth-1) d`` (capped at
    ``h_tangent``) at distance ``d``, tangential size ``h_tangent`` (length units)."""
    return BoundaryLayer(curves, h_normal, h_tangent, growth)
