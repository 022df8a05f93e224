"""Isotropic sizes set on curves (or points) and grown away from them by the gradation bound.

The local size builders (:mod:`~anisomesh.metric.curvature`, :mod:`~anisomesh.metric.region`)
ask for a size ``h0`` at the nearest source point and, at distance ``d`` from it,
``h0 + ln(beta) * d``: exactly the growth Borouchaki-Hecht-Frey gradation
(:mod:`anisomesh.metric.gradation`) allows from an isotropic size ``h0`` (``beta`` is the
gradation factor), so the fine size does not spread across the domain and, intersected with a
base metric, they hand over to the base where the grown size passes the base's.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from ..defaults import DEFAULT_GRADATION
from ..errors import MetricError
from .tensors import sizes_to_tensor

#: size (times the sources' extent) that stands for "no constraint": a finite isotropic size
#: so that the tensors stay SPD, large enough that no base metric of a domain holding the
#: sources is coarser
UNCONSTRAINED = 1e3


def growth_rate(beta: Optional[float], source: str) -> float:
    """``ln(beta)``: size growth per unit length; ``None`` takes the engine's default
    gradation :data:`anisomesh.defaults.DEFAULT_GRADATION`; :class:`MetricError` when ``beta``
    is not a finite factor > 1."""
    beta = DEFAULT_GRADATION if beta is None else float(beta)
    if not (np.isfinite(beta) and beta > 1.0):
        raise MetricError(f"{source}: the growth factor must be finite and > 1, got {beta}")
    return math.log(beta)


def extent(curves: Sequence, points: np.ndarray) -> float:
    """Diagonal of the bounding box of ``curves`` (sampled) and ``points`` (length units)."""
    parts = [np.asarray(points, float).reshape(-1, 2)]
    for c in curves:
        parts.append(np.asarray(c.point(np.linspace(float(c.t0), float(c.t1), 65)), float).reshape(-1, 2))
    xy = np.concatenate(parts)
    return float(np.hypot(*np.ptp(xy, axis=0)))


def isotropic(h: np.ndarray) -> np.ndarray:
    """``(N, 2, 2)`` tensors of the isotropic sizes ``h`` ``(N,)``."""
    return sizes_to_tensor(h, h, np.zeros_like(h))
