"""Curves backed by FreeCAD's Part geometry, following anisomesh's curve protocol.

A :class:`PartCurve` wraps one sketch geometry (``Part.LineSegment``, ``Part.ArcOfCircle``,
``Part.Circle``, ``Part.Ellipse``, ``Part.ArcOfEllipse``, ``Part.ArcOfParabola``,
``Part.ArcOfHyperbola``, ``Part.BSplineCurve``) in *sketch* coordinates (z = 0).  Its parameter
is the Part curve's own parameter on ``[FirstParameter, LastParameter]``, and every evaluation
goes to the OpenCASCADE curve (``value``, ``getD1``, ``parameter``): split points, encroachment
tests and mid-edge nodes all lie on the exact sketch curve, never on a polyline.
"""
from __future__ import annotations

from typing import Callable, List

import numpy as np
from numpy.typing import ArrayLike

import FreeCAD

#: Part geometry type names a sketch may hold that are meshed as curves.
CURVE_TYPES = ("LineSegment", "ArcOfCircle", "Circle", "Ellipse", "ArcOfEllipse",
               "ArcOfParabola", "ArcOfHyperbola", "BSplineCurve")


class PartCurve:
    """One sketch geometry as a protocol curve (``t0``, ``t1``, vectorised ``point``/``derivative``).

    ``geometry`` is a Part curve in sketch coordinates; ``geo_index`` is its index in
    ``sketch.Geometry`` (used in messages and FEM group names).
    """

    def __init__(self, geometry, geo_index: int):
        self.geometry = geometry
        self.geo_index = int(geo_index)
        self.type_name = type(geometry).__name__
        self.t0 = float(geometry.FirstParameter)
        self.t1 = float(geometry.LastParameter)

    def breaks(self) -> np.ndarray:
        """Interior knots of a B-spline, where it is less smooth (quadrature panels end there:
        :mod:`anisomesh.geometry.ops`); no breaks for the other geometry types."""
        knots = getattr(self.geometry, "getKnots", None)
        if knots is None:
            return np.zeros(0)
        k = np.asarray(knots(), dtype=float)
        lo, hi = min(self.t0, self.t1), max(self.t0, self.t1)
        return np.unique(k[(k > lo) & (k < hi)])

    def describe(self) -> str:
        """Human-readable name for messages: ``"sketch geometry 3 (ArcOfCircle)"``."""
        return f"sketch geometry {self.geo_index} ({self.type_name})"

    def __repr__(self) -> str:
        return f"PartCurve({self.describe()}, t=[{self.t0:.6g}, {self.t1:.6g}])"

    @staticmethod
    def _xy(t: ArrayLike, vectors: Callable[[List[float]], List["FreeCAD.Vector"]]) -> np.ndarray:
        """Shape handling around ``vectors(list of parameters) -> list of FreeCAD vectors``."""
        arr = np.asarray(t, dtype=float)
        vs = vectors(np.atleast_1d(arr).ravel().tolist())
        out = np.array([[v.x for v in vs], [v.y for v in vs]], dtype=float).T
        return out[0] if arr.ndim == 0 else out.reshape(arr.shape + (2,))

    def point(self, t: ArrayLike) -> np.ndarray:
        """Point(s) ``(x, y)`` in the sketch plane at parameter(s) ``t`` (Part ``value``)."""
        return self._xy(t, lambda us: list(map(self.geometry.value, us)))

    def derivative(self, t: ArrayLike) -> np.ndarray:
        """First derivative d(point)/dt at parameter(s) ``t`` (Part ``getD1``)."""
        return self._xy(t, lambda us: [d[1] for d in map(self.geometry.getD1, us)])

    def second_derivative(self, t: ArrayLike) -> np.ndarray:
        """Second derivative d^2(point)/dt^2 at parameter(s) ``t`` (Part ``getD2``); used by
        projections onto the curve (e.g. the boundary-layer metric) when present."""
        return self._xy(t, lambda us: [d[2] for d in map(self.geometry.getD2, us)])

    def project(self, xy: ArrayLike) -> np.ndarray:
        """Parameter(s) of the curve point(s) closest to ``xy`` (Part ``parameter``), clamped to [t0, t1]."""
        pts = np.atleast_2d(np.asarray(xy, dtype=float))
        g = self.geometry
        u = np.array([g.parameter(FreeCAD.Vector(float(x), float(y), 0.0)) for x, y in pts])
        u = np.clip(u, min(self.t0, self.t1), max(self.t0, self.t1))
        return u[0] if np.ndim(xy) == 1 else u

    def distance(self, xy: ArrayLike) -> np.ndarray:
        """Distance(s) from ``xy`` to the curve, through :meth:`project` then :meth:`point`."""
        pts = np.atleast_2d(np.asarray(xy, dtype=float))
        d = np.hypot(*(self.point(self.project(pts)) - pts).T)
        return d[0] if np.ndim(xy) == 1 else d
