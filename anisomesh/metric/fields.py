"""Metric fields: callables ``(N, 2) points -> (N, 2, 2)`` SPD tensors, and simple builders.

Any callable with that signature is a metric for the engine.  The builders here return
:class:`Metric` objects, which add ``describe()`` (a one-line human description) and size
estimates ``h_min`` / ``h_max`` (length units, ``None`` when unknown) that the engine may use
for spatial-index radii and grids.  Points may be given as ``(N, 2)`` or a single ``(2,)``
point (treated as ``N = 1``); the result is always ``(N, 2, 2)``.
"""
from __future__ import annotations

from typing import Callable, Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike

from ..errors import MetricError
from .tensors import intersect_abc, join, sizes_to_tensor, split

MetricFn = Callable[[np.ndarray], np.ndarray]


def as_points(points: ArrayLike) -> np.ndarray:
    """``points`` as a float ``(N, 2)`` array (a single ``(2,)`` point gives ``N = 1``)."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim == 1 and pts.shape == (2,):
        return pts.reshape(1, 2)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points must have shape (N, 2), got {pts.shape}")
    return pts


class Metric:
    """Base of the metric builders; subclasses implement ``_eval(points) -> (N, 2, 2)``."""

    h_min: Optional[float] = None
    h_max: Optional[float] = None

    def __call__(self, points: ArrayLike) -> np.ndarray:
        return self._eval(as_points(points))

    def _eval(self, pts: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def size_floor(self, pts: np.ndarray, enough: Optional[np.ndarray] = None) -> Optional[np.ndarray]:
        """A lower bound of the smallest size at each of the ``(N, 2)`` points, cheaper than
        evaluating the field, or None when this field has none (what
        :class:`~.capped.InputCapped` uses to skip the points its cap cannot bind).  With
        ``enough`` (N,), the bound need not be tight where the smallest size is below
        ``enough`` (the caller only asks whether the bound is: it is then, either way)."""
        return None

    def describe(self) -> str:
        return type(self).__name__

    def __repr__(self) -> str:
        return f"<{self.describe()}>"


class _Wrapped(Metric):
    """A plain user callable seen as a :class:`Metric` (no size estimates)."""

    def __init__(self, fn: MetricFn):
        self.fn = fn

    def _eval(self, pts: np.ndarray) -> np.ndarray:
        return np.asarray(self.fn(pts), dtype=float)

    def describe(self) -> str:
        return f"callable {getattr(self.fn, '__name__', type(self.fn).__name__)}"


def as_metric(metric: MetricFn) -> Metric:
    """``metric`` itself when it is a :class:`Metric`, else a wrapper with ``describe()``."""
    if isinstance(metric, Metric):
        return metric
    if not callable(metric):
        raise TypeError(f"a metric must be callable (N, 2) -> (N, 2, 2), got {type(metric).__name__}")
    return _Wrapped(metric)


class Constant(Metric):
    """The same tensor everywhere."""

    def __init__(self, h1: float, h2: float, angle: float = 0.0):
        h1, h2, angle = float(h1), float(h2), float(angle)
        for name, h in (("h1", h1), ("h2", h2)):
            if not (np.isfinite(h) and h > 0.0):
                raise MetricError(f"constant metric: {name} must be a finite size > 0, got {h}")
        if not np.isfinite(angle):
            raise MetricError(f"constant metric: angle must be finite, got {angle}")
        self.h1, self.h2, self.angle = h1, h2, angle
        self.tensor = sizes_to_tensor(h1, h2, angle)
        self.h_min, self.h_max = min(h1, h2), max(h1, h2)

    def _eval(self, pts: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.tensor, (len(pts), 2, 2)).copy()

    def size_floor(self, pts: np.ndarray, enough: Optional[np.ndarray] = None) -> np.ndarray:
        return np.full(len(pts), self.h_min)

    def describe(self) -> str:
        return (f"constant h1={self.h1:g} h2={self.h2:g} "
                f"angle={np.degrees(self.angle):g} deg")


def constant(h1: float, h2: float, angle: float = 0.0) -> Constant:
    """Constant metric: size ``h1`` along direction ``angle`` (radians), ``h2`` across."""
    return Constant(h1, h2, angle)


def _check_sizes(pts: np.ndarray, h1: np.ndarray, h2: np.ndarray, angle: np.ndarray,
                 source: str) -> None:
    """Raise :class:`MetricError` at the first point with a non-positive or non-finite size."""
    bad = ~(np.isfinite(h1) & np.isfinite(h2) & np.isfinite(angle) & (h1 > 0.0) & (h2 > 0.0))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        x, y = pts[i]
        raise MetricError(f"{source} at point {i} ({x:.6g}, {y:.6g}): sizes must be finite and > 0, "
                          f"got h1={h1[i]:.6g}, h2={h2[i]:.6g}, angle={angle[i]:.6g}", point=(x, y))


class FromSizes(Metric):
    """Metric from a size function ``fn(x, y) -> (h1, h2, angle)`` on arrays."""

    def __init__(self, fn: Callable[[np.ndarray, np.ndarray], Tuple], label: str = "",
                 h_min: Optional[float] = None, h_max: Optional[float] = None):
        self.fn = fn
        self.label = label or getattr(fn, "__name__", "sizes")
        self.h_min = None if h_min is None else float(h_min)
        self.h_max = None if h_max is None else float(h_max)

    def sizes(self, pts: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(h1, h2, angle)`` at ``pts``, each broadcast to shape ``(N,)`` and validated."""
        pts = as_points(pts)
        out = self.fn(pts[:, 0], pts[:, 1])
        if not isinstance(out, (tuple, list)) or len(out) != 3:
            raise MetricError(f"size function {self.label} must return (h1, h2, angle)")
        n = len(pts)
        h1, h2, angle = (np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in out)
        _check_sizes(pts, h1, h2, angle, f"size function {self.label}")
        return h1, h2, angle

    def _eval(self, pts: np.ndarray) -> np.ndarray:
        return sizes_to_tensor(*self.sizes(pts))

    def describe(self) -> str:
        return f"sizes {self.label}"


def from_sizes(fn: Callable[[np.ndarray, np.ndarray], Tuple], label: str = "",
               h_min: Optional[float] = None, h_max: Optional[float] = None) -> FromSizes:
    """Metric from ``fn(x, y) -> (h1, h2, angle)``: sizes (length units) and the direction
    (radians) of ``h1``; ``fn`` gets coordinate arrays and may return scalars (broadcast).
    ``h_min``/``h_max``: the caller's bounds of the sizes, when known (else ``None``)."""
    return FromSizes(fn, label, h_min=h_min, h_max=h_max)


def from_expressions(h1: str, h2: str, angle: str = "0") -> FromSizes:
    """Metric from three expression strings in ``x``, ``y`` (see :mod:`anisomesh.expr`).

    Example: ``from_expressions("0.1", "0.005 + 0.4*abs(x - 0.5)", "0")``.  Syntax errors
    raise :class:`anisomesh.errors.ExpressionError` naming the offending token.
    """
    from ..expr import compile_expression
    f1, f2, fa = (compile_expression(str(t)) for t in (h1, h2, angle))

    def sizes(x: np.ndarray, y: np.ndarray):
        return f1(x, y), f2(x, y), fa(x, y)

    return FromSizes(sizes, label=f"h1={h1!s} h2={h2!s} angle={angle!s}")


class Intersection(Metric):
    """Pointwise intersection of metrics (the smaller size wins in every direction)."""

    def __init__(self, metrics):
        self.metrics = [as_metric(m) for m in metrics]
        if not self.metrics:
            raise MetricError("intersect needs at least one metric")
        # estimates: the intersection of crossing thin ellipses can be somewhat finer still
        hs = [m.h_min for m in self.metrics]
        self.h_min = min(hs) if all(h is not None for h in hs) else None
        # the intersection is finer than each part, so any part's h_max bounds it
        hx = [m.h_max for m in self.metrics if m.h_max is not None]
        self.h_max = min(hx) if hx else None

    def _eval(self, pts: np.ndarray) -> np.ndarray:
        abc = split(self.metrics[0](pts))
        for m in self.metrics[1:]:
            abc = intersect_abc(*abc, *split(m(pts)))
        return join(*abc)

    def describe(self) -> str:
        return "intersect(" + ", ".join(m.describe() for m in self.metrics) + ")"


class Clamped(Metric):
    """``metric`` with its sizes clamped to ``[h_min, h_max]`` (eigenvalues to ``[1 / h_max^2,
    1 / h_min^2]``; None leaves that side open): what ``generate`` meshes for with its
    ``h_min``/``h_max`` options.  No size estimates (the engine's grid and indexes take them
    from the graded field)."""

    def __init__(self, metric: MetricFn, h_min: Optional[float], h_max: Optional[float]):
        self.metric = as_metric(metric)
        self.lo = 0.0 if h_max is None else 1.0 / float(h_max) ** 2
        self.hi = np.inf if h_min is None else 1.0 / float(h_min) ** 2
        self.bounds = (h_min, h_max)

    def _eval(self, pts: np.ndarray) -> np.ndarray:
        w, v = np.linalg.eigh(np.asarray(self.metric(pts), dtype=float))
        w = np.clip(w, self.lo, self.hi)
        return np.einsum("nij,nj,nkj->nik", v, w, v)

    def size_floor(self, pts: np.ndarray, enough: Optional[np.ndarray] = None) -> Optional[np.ndarray]:
        # a clamped size below ``enough`` is an inner one below it, or h_min is below it
        floor = self.metric.size_floor(pts, enough)
        h_min, h_max = self.bounds
        return None if floor is None else np.clip(floor, h_min or 0.0, np.inf if h_max is None else h_max)

    def describe(self) -> str:
        return f"{self.metric.describe()} clamped to sizes {self.bounds}"


def intersect(m1: MetricFn, m2: MetricFn, *more: MetricFn) -> Intersection:
    """Metric whose unit ellipse is the largest one inside those of all arguments."""
    return Intersection((m1, m2) + more)
