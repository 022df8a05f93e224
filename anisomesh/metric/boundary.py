"""Boundary-layer metric: thin cells along curves, growing geometrically away from them, and
nothing imposed beyond the layer but the gradation bound's growth.

Inside the layer, at distance ``d`` from the nearest curve, the size across the curve is
``h_n(d) = h_normal + (growth - 1) * d`` capped at ``h_tangent``: this is the thickness of
the k-th layer of a geometric stack whose layers grow by ``growth`` (layer k starts at
``d_k = h_normal (growth^k - 1)/(growth - 1)`` and has thickness ``h_normal growth^k =
h_normal + (growth - 1) d_k``).  The size along the curve is ``h_tangent``.  The direction
across is that from the nearest curve point to the query (smooth around convex corners), or
the curve normal on the curve itself.

The layer ends at its thickness ``T``: by default where the normal size has grown to
``h_tangent``, ``T = (h_tangent - h_normal) / (growth - 1)``, or the caller's ``thickness``.
Beyond it the layer must stop constraining, so that ``intersect(base, boundary_layer(...))``
is the base metric away from the layer (a layer whose far field stayed at ``h_tangent`` made a
400 x 200 plate with a hole meshed entirely at the layer's tangential size: 81,000 triangles
where 4,000 do).  It does so with an explicit growth at the gradation bound's rate: at
``d = T + s`` the layer's edge tensor ``M(T)`` is grown as Borouchaki-Hecht-Frey gradation
(:mod:`anisomesh.metric.gradation`) grows it over ``s`` along the normal, every size times
``1 + ln(gradation) * s / h_n(T)`` (isotropic ``h_tangent + ln(gradation) * s`` for the default
thickness).  So the layer alone is a finite, graded metric, and intersected with a base it
hands over to the base where the grown size passes the base's, as the engine's own gradation
(same ``gradation`` by default, :data:`anisomesh.defaults.DEFAULT_GRADATION`) would have
graded the step from the layer to the base.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from ..defaults import DEFAULT_GRADATION
from ..errors import MetricError
from .fields import Metric
from .nearest import CurveProjector
from .tensors import sizes_to_tensor


def _positive(value: float, name: str) -> float:
    """``value`` as a float, or :class:`MetricError` when it is not finite and > 0."""
    value = float(value)
    if not (np.isfinite(value) and value > 0):
        raise MetricError(f"boundary_layer: {name} must be finite and > 0, got {value}")
    return value


class BoundaryLayer(Metric):
    """See :func:`boundary_layer`."""

    def __init__(self, curves: Sequence, h_normal: float, h_tangent: float, growth: float,
                 thickness: Optional[float] = None, gradation: float = DEFAULT_GRADATION):
        h_normal, h_tangent = _positive(h_normal, "h_normal"), _positive(h_tangent, "h_tangent")
        growth, gradation = float(growth), float(gradation)
        if not (np.isfinite(growth) and growth >= 1.0):
            raise MetricError(f"boundary_layer: growth must be >= 1, got {growth}")
        if not (np.isfinite(gradation) and gradation > 1.0):
            raise MetricError(f"boundary_layer: gradation must be a finite factor > 1 (the growth "
                              f"beyond the layer), got {gradation}")
        if not len(curves):
            raise MetricError("boundary_layer: needs at least one curve")
        if thickness is None:
            if growth == 1.0 and h_normal < h_tangent:
                raise MetricError(f"boundary_layer: with growth 1 the normal size {h_normal:g} never "
                                  f"grows to h_tangent {h_tangent:g}: give the layer's thickness")
            thickness = 0.0 if h_normal >= h_tangent else (h_tangent - h_normal) / (growth - 1.0)
        elif not (np.isfinite(float(thickness)) and float(thickness) >= 0):
            raise MetricError(f"boundary_layer: thickness must be finite and >= 0, got {thickness}")
        self.curves = list(curves)
        self.h_normal, self.h_tangent, self.growth = h_normal, h_tangent, growth
        self.thickness, self.gradation = float(thickness), gradation
        self.h_min, self.h_max = min(h_normal, h_tangent), None   # unbounded beyond the layer
        self._projector = CurveProjector(self.curves, spacing=min(h_tangent, 10.0 * h_normal))

    def normal_size(self, d: np.ndarray) -> np.ndarray:
        """``h_n(d)``: size across the curves at distance ``d`` inside the layer (capped at
        ``h_tangent``)."""
        return np.minimum(self.h_normal + (self.growth - 1.0) * d, self.h_tangent)

    def growth_factor(self, d: np.ndarray) -> np.ndarray:
        """Factor (>= 1) every size of the layer's edge tensor is grown by at distance ``d``:
        ``1 + ln(gradation) (d - T) / h_n(T)`` beyond the thickness ``T``, 1 inside."""
        edge = float(self.normal_size(np.array(self.thickness)))
        return 1.0 + math.log(self.gradation) * np.maximum(d - self.thickness, 0.0) / edge

    def _eval(self, pts: np.ndarray) -> np.ndarray:
        d, foot, tan, _ = self._projector.project(pts)
        off = pts - foot
        scale = max(self.h_normal, 1e-300)
        on_curve = d <= 1e-6 * scale
        # tangent direction: perpendicular to (query - foot), or the curve tangent on the curve
        tx = np.where(on_curve, tan[:, 0], -off[:, 1])
        ty = np.where(on_curve, tan[:, 1], off[:, 0])
        angle = np.arctan2(ty, tx)
        grow = self.growth_factor(d)
        hn = self.normal_size(np.minimum(d, self.thickness)) * grow
        return sizes_to_tensor(self.h_tangent * grow, hn, angle)

    def describe(self) -> str:
        return (f"boundary_layer on {len(self.curves)} curve(s) h_normal={self.h_normal:g} "
                f"h_tangent={self.h_tangent:g} growth={self.growth:g} thickness={self.thickness:g}")


def boundary_layer(curves: Sequence, h_normal: float, h_tangent: float, growth: float, *,
                   thickness: Optional[float] = None,
                   gradation: float = DEFAULT_GRADATION) -> BoundaryLayer:
    """Metric refined across ``curves`` in a layer, imposing only graded growth beyond it.

    In the layer (distance ``d`` up to ``thickness``): normal size ``h_normal + (growth-1) d``
    capped at ``h_tangent``, tangential size ``h_tangent`` (length units).  ``thickness``
    defaults to where the normal size reaches ``h_tangent``; with ``growth == 1`` it must be
    given.  Beyond it the sizes grow by ``ln(gradation)`` per unit of metric length (the
    gradation bound's rate), so that ``intersect(base, boundary_layer(...))`` is the base
    metric once the grown sizes pass the base's.  :class:`MetricError` names a bad value.
    """
    return BoundaryLayer(curves, h_normal, h_tangent, growth, thickness=thickness, gradation=gradation)
