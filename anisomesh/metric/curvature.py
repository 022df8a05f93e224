"""Sizes from curvature: about ``elements_per_turn`` elements per full turn of each curve.

At a curve point of radius of curvature ``R`` the size is ``2 pi R / elements_per_turn``
(``R`` from the curve's own derivatives, ``|c'|^3 / |c' x c''|``: circles and arcs, ellipses,
Beziers, B-splines alike; FEM's Gmsh mesh object does the same, 12 per turn by default),
clipped to ``[h_min, h_max]``.  Straight curves (and straight stretches, where ``R`` is
infinite) impose nothing.  Away from the curves the size grows explicitly at the gradation
bound's rate (:mod:`anisomesh.metric.growth`): ``h(foot) + ln(gradation) d`` at distance ``d``
from the nearest point of a curved curve, so the fine size stays near the curve and the
engine's gradation has nothing left to do across the domain (along a curve whose curvature
changes fast it still bounds the change).  The sizes are isotropic: curvature asks for short
edges along the curve, and FEM's stress peaks at fillets and holes for short edges across it.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from ..errors import MetricError
from .fields import Metric
from .growth import UNCONSTRAINED, extent, growth_rate, isotropic
from .nearest import CurveProjector, second_derivative

#: samples per curve to find its smallest size and whether it is straight
PROBES = 257
#: a curve turning by less than this (radians, max curvature x length) is straight
STRAIGHT_TURN = 1e-9


def curvature_of(curve, t: np.ndarray) -> np.ndarray:
    """Unsigned curvature ``|c' x c''| / |c'|^3`` of ``curve`` at parameters ``t`` (1/length)."""
    t = np.asarray(t, float).reshape(-1)
    d1 = np.asarray(curve.derivative(t), float).reshape(-1, 2)
    d2 = second_derivative(curve, t)
    speed = np.hypot(d1[:, 0], d1[:, 1])
    cross = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    return np.where(speed > 0.0, cross / np.where(speed > 0.0, speed, 1.0) ** 3, 0.0)


def _optional_size(value: Optional[float], name: str) -> Optional[float]:
    if value is None:
        return None
    value = float(value)
    if not (np.isfinite(value) and value > 0.0):
        raise MetricError(f"curvature: {name} must be None or finite and > 0, got {value}")
    return value


class Curvature(Metric):
    """See :func:`curvature`."""

    def __init__(self, curves: Sequence, elements_per_turn: float = 12.0, h_min: Optional[float] = None,
                 h_max: Optional[float] = None, gradation: Optional[float] = None):
        n = float(elements_per_turn)
        if not (np.isfinite(n) and n > 0.0):
            raise MetricError(f"curvature: elements_per_turn must be finite and > 0, got {elements_per_turn}")
        lo, hi = _optional_size(h_min, "h_min"), _optional_size(h_max, "h_max")
        if lo is not None and hi is not None and lo > hi:
            raise MetricError(f"curvature: h_min = {lo:g} is larger than h_max = {hi:g}")
        if not len(curves):
            raise MetricError("curvature: needs at least one curve")
        self.curves = list(curves)
        self.elements_per_turn, self.rate = n, growth_rate(gradation, "curvature")
        self.unconstrained = UNCONSTRAINED * max(extent(self.curves, np.empty((0, 2))), 1e-300)
        self._lo, self._hi = (lo or 0.0), (hi or self.unconstrained)
        self.curved = []          # indices into self.curves of the curves that turn
        smallest = np.inf
        for k, c in enumerate(self.curves):
            t = np.linspace(float(c.t0), float(c.t1), PROBES)
            pts = np.asarray(c.point(t), float).reshape(-1, 2)
            length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
            kappa = curvature_of(c, t)
            if kappa.max() * length > STRAIGHT_TURN:
                self.curved.append(k)
                smallest = min(smallest, float(self.size_at(kappa).min()))
        self.h_min = smallest if self.curved else self.unconstrained
        self.h_max = None
        self._projector = (CurveProjector([self.curves[k] for k in self.curved], spacing=self.h_min)
                           if self.curved else None)

    def size_at(self, kappa: np.ndarray) -> np.ndarray:
        """Size ``2 pi / (elements_per_turn kappa)`` on a curve of curvature ``kappa``, clipped
        to ``[h_min, h_max]`` (zero curvature: ``h_max``, or unconstrained)."""
        with np.errstate(divide="ignore"):
            h = 2.0 * math.pi / (self.elements_per_turn * np.asarray(kappa, float))
        return np.clip(h, self._lo, self._hi)

    def _eval(self, pts: np.ndarray) -> np.ndarray:
        if self._projector is None:
            return isotropic(np.full(len(pts), self.unconstrained))
        d, _, _, which, t = self._projector.locate(pts)
        h0 = np.empty(len(pts))
        for k in np.unique(which):
            sel = which == k
            h0[sel] = self.size_at(curvature_of(self._projector.curves[k], t[sel]))
        return isotropic(h0 + self.rate * d)

    def describe(self) -> str:
        return (f"curvature of {len(self.curved)} curved of {len(self.curves)} curve(s), "
                f"{self.elements_per_turn:g} elements per turn")


def curvature(curves: Sequence, elements_per_turn: float = 12.0, h_min: Optional[float] = None,
              h_max: Optional[float] = None, gradation: Optional[float] = None) -> Curvature:
    """Isotropic sizes of ``elements_per_turn`` elements per full turn of each of ``curves``:
    ``2 pi R / elements_per_turn`` at radius of curvature ``R``, clipped to ``[h_min, h_max]``
    (length units), grown by ``ln(gradation)`` per unit length away from the curves
    (``gradation`` None: :data:`anisomesh.defaults.DEFAULT_GRADATION`).  Straight curves impose
    nothing.  Use it intersected with a base metric: ``intersect(base, curvature(curves))``."""
    return Curvature(curves, elements_per_turn, h_min=h_min, h_max=h_max, gradation=gradation)
