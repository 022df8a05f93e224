"""The curve protocol shared by the numpy curves and the FreeCAD-backed curves.

A curve is a regular parametric map ``t -> (x, y)`` on ``[t0, t1]``.  ``point`` and
``derivative`` are vectorised: a scalar ``t`` gives shape ``(2,)``, an array of shape
``(n,)`` gives ``(n, 2)``.  Coordinates are in the plane of the domain (for FreeCAD: the
sketch plane).  The engine only ever calls these two methods (and ``t0``/``t1``), so any
object following this protocol can be meshed exactly.

Optional: ``breaks()`` returns the parameters strictly inside ``(t0, t1)`` where the curve is
less smooth than elsewhere (a B-spline's distinct interior knots).  Quadrature in
:mod:`anisomesh.geometry.ops` puts panel ends there, so that no Gauss rule spans a jump of a
derivative; a curve without it is taken as smooth on its whole range.

Optional: ``nearest_params(points)`` returns, for ``(N, 2)`` points, the parameters in
``[t0, t1]`` of the curve's nearest points in closed form (segments and circular arcs, numpy
or FreeCAD's); the metric's curve projections (:mod:`anisomesh.metric.nearest`) then skip
their Newton steps.  A curve without it is projected by samples and Newton.

Optional: ``jet(t)`` returns the point, first and second derivative at the parameters ``t``
(1-D) as three ``(n, 2)`` arrays, from one pass where the curve can share the work (a
B-spline's basis functions, an ellipse's cosines, FreeCAD's ``getD2``); Newton's steps onto
the curve use it instead of three separate evaluations.
"""
from __future__ import annotations

from typing import Protocol, Tuple, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike


@runtime_checkable
class CurveProtocol(Protocol):
    """What the engine needs of a curve."""

    t0: float
    t1: float

    def point(self, t: ArrayLike) -> np.ndarray:  # pragma: no cover - protocol
        ...

    def derivative(self, t: ArrayLike) -> np.ndarray:  # pragma: no cover - protocol
        ...


class Curve:
    """Base class of the numpy curves: parameter bounds plus vectorised evaluation.

    Subclasses implement ``_point(t)`` and ``_derivative(t)`` for a 1-D float array ``t``
    and return ``(n, 2)`` arrays; this class handles scalar/array shapes.
    """

    t0: float = 0.0
    t1: float = 1.0

    def _point(self, t: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _derivative(self, t: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    @staticmethod
    def _shape(t: ArrayLike, fn) -> np.ndarray:
        arr = np.asarray(t, dtype=float)
        out = fn(np.atleast_1d(arr).ravel())
        return out[0] if arr.ndim == 0 else out.reshape(arr.shape + (2,))

    def point(self, t: ArrayLike) -> np.ndarray:
        """Point(s) of the curve at parameter(s) ``t``."""
        return self._shape(t, self._point)

    def derivative(self, t: ArrayLike) -> np.ndarray:
        """First derivative d(point)/dt at parameter(s) ``t``."""
        return self._shape(t, self._derivative)

    def breaks(self) -> np.ndarray:
        """Parameters inside ``(t0, t1)`` where a derivative may jump; none for a smooth curve."""
        return np.zeros(0)

    @property
    def closed(self) -> bool:
        """True when the start and end points coincide (full circle, closed spline)."""
        a, b = self.point(self.t0), self.point(self.t1)
        scale = max(1e-300, float(np.ptp(self.point(np.linspace(self.t0, self.t1, 9)), axis=0).max()))
        return bool(np.hypot(*(a - b)) <= 1e-12 * scale)


class Joined(Curve):
    """``curve`` with its end points moved to ``start`` and ``end`` (a join within tolerance).

    ``point(t) = curve.point(t) + (1 - s) (start - curve.point(t0)) + s (end - curve.point(t1))``
    with ``s = (t - t0) / (t1 - t0)``: the offset varies linearly in the parameter, so the
    curve keeps its parametrisation, passes exactly through the joined vertices and moves
    nowhere by more than the larger end gap.  :class:`~anisomesh.geometry.Domain` holds such a
    view of every curve whose end it moved, so that the engine, the mesh and
    :func:`anisomesh.verify` all see curves that really meet at the joined points.
    """

    def __init__(self, curve, start: ArrayLike, end: ArrayLike):
        self.curve = curve
        self.t0, self.t1 = float(curve.t0), float(curve.t1)
        ends = np.asarray(curve.point(np.array([self.t0, self.t1])), dtype=float).reshape(2, 2)
        self.shift = np.asarray([start, end], dtype=float).reshape(2, 2) - ends
        self._rate = (self.shift[1] - self.shift[0]) / (self.t1 - self.t0)
        second = getattr(curve, "second_derivative", None)
        if second is not None:          # the offset is linear in t: second derivative unchanged
            self.second_derivative = second
        if callable(getattr(curve, "jet", None)):
            self.jet = self._jet
        breaks = getattr(curve, "breaks", None)
        if breaks is not None:
            self.breaks = breaks

    def _point(self, t: np.ndarray) -> np.ndarray:
        s = ((t - self.t0) / (self.t1 - self.t0))[:, None]
        base = np.asarray(self.curve.point(t), dtype=float).reshape(-1, 2)
        return base + (1.0 - s) * self.shift[0] + s * self.shift[1]

    def _derivative(self, t: np.ndarray) -> np.ndarray:
        return np.asarray(self.curve.derivative(t), dtype=float).reshape(-1, 2) + self._rate

    def _jet(self, t: ArrayLike) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The curve's jet (see the module docstring) with the offset added: ``jet`` when
        the curve has one."""
        t = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
        base, first, second = self.curve.jet(t)
        s = ((t - self.t0) / (self.t1 - self.t0))[:, None]
        return base + (1.0 - s) * self.shift[0] + s * self.shift[1], first + self._rate, second

    def describe(self) -> str:
        own = getattr(self.curve, "describe", None)
        name = own() if callable(own) else type(self.curve).__name__
        gap = float(np.hypot(*self.shift.T).max())
        return f"{name}, end moved by {gap:.3g} to join"
