"""Curves backed by FreeCAD's Part geometry, following anisomesh's curve protocol.

A :class:`PartCurve` wraps one sketch geometry (``Part.LineSegment``, ``Part.ArcOfCircle``,
``Part.Circle``, ``Part.Ellipse``, ``Part.ArcOfEllipse``, ``Part.ArcOfParabola``,
``Part.ArcOfHyperbola``, ``Part.BSplineCurve``) in *sketch* coordinates (z = 0).  Its parameter
is the Part curve's own parameter on ``[FirstParameter, LastParameter]``, and every evaluation
is of the exact sketch curve, never of a polyline: split points, encroachment tests and
mid-edge nodes all lie on it.

Lines, circles, ellipses and their arcs are evaluated in closed form with numpy from the Part
geometry's own frame (``StartPoint`` and direction; ``Center``, ``XAxis``, ``YAxis`` and radii),
the formulas OpenCASCADE's ``ElCLib`` evaluates, checked against Part's ``value``/``getD1``/
``getD2`` when the curve is made (:data:`CLOSED_FORM_TOL`).  Part costs about 1-2 us per
parameter in a Python loop, and the metric's distance-to-curve Newton steps on a gradation
grid ask for about a million of them on a sketch with a mesh region: the closed form made a
plate-with-hole mesh 2-3 times faster.  Other types (and a frame that fails the check) go to
the OpenCASCADE curve (``value``, ``getD1``, ``getD2``); :meth:`PartCurve.project` always does
(``parameter``).  Lines and circular arcs with a closed form also have the closed form of
their nearest point, ``nearest_params`` (what the metric's curve projections use in place
of their Newton steps: ``metric.nearest``).
"""
from __future__ import annotations

from typing import Callable, List, Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike

import FreeCAD

from ..geometry.curves import nearest_arc_parameter

#: Part geometry type names a sketch may hold that are meshed as curves.
CURVE_TYPES = ("LineSegment", "ArcOfCircle", "Circle", "Ellipse", "ArcOfEllipse",
               "ArcOfParabola", "ArcOfHyperbola", "BSplineCurve")
#: largest difference (relative to the curve's size) between the closed form and Part's own
#: evaluation at the check parameters for the closed form to be used
CLOSED_FORM_TOL = 1e-12

#: a closed-form evaluator: (parameters (N,), derivative order 0/1/2) -> (N, 2)
ClosedForm = Callable[[np.ndarray, int], np.ndarray]


def _xy_of(v) -> np.ndarray:
    return np.array([float(v.x), float(v.y)])


def _line_form(g) -> ClosedForm:
    """``StartPoint + (t - t0) e`` with ``e`` the unit direction (Part's line parameter is arc length)."""
    a, b, t0 = _xy_of(g.StartPoint), _xy_of(g.EndPoint), float(g.FirstParameter)
    e = (b - a) / float(np.hypot(*(b - a)))

    def form(t: np.ndarray, order: int) -> np.ndarray:
        if order == 0:
            return a + (t - t0)[:, None] * e
        return np.broadcast_to(e if order == 1 else np.zeros(2), (len(t), 2)).copy()
    return form


def _conic_form(g, rx: float, ry: float) -> ClosedForm:
    """``Center + rx cos(t) XAxis + ry sin(t) YAxis`` (circle: rx = ry = Radius) and its derivatives."""
    c, x, y = _xy_of(g.Center), _xy_of(g.XAxis), _xy_of(g.YAxis)
    x, y = rx * x, ry * y

    def form(t: np.ndarray, order: int) -> np.ndarray:
        co, si = np.cos(t)[:, None], np.sin(t)[:, None]
        if order == 0:
            return c + co * x + si * y
        if order == 1:
            return -si * x + co * y
        return -co * x - si * y
    return form


#: a closed-form nearest point: points (N, 2) -> the curve parameters of their nearest points
NearestForm = Callable[[np.ndarray], np.ndarray]


def _nearest_form(g, t0: float, t1: float) -> Optional[NearestForm]:
    """The closed form of the nearest point of a Part line (the projection onto it, clamped
    to ``[t0, t1]``) or circular arc (the angle in the circle's frame, taken into ``[t0, t0 +
    2 pi)``, the nearer end past the arc's end: ``geometry.curves.nearest_arc_parameter``), None for
    other types.  Only called for curves whose closed-form evaluation passed its check, so
    the frame (``StartPoint`` and direction; ``Center``, ``XAxis``, ``YAxis``) is Part's."""
    name = type(g).__name__
    if name == "LineSegment":
        a, b = _xy_of(g.StartPoint), _xy_of(g.EndPoint)
        e = (b - a) / float(np.hypot(*(b - a)))

        def line(points: np.ndarray) -> np.ndarray:
            q = np.asarray(points, dtype=float).reshape(-1, 2) - a
            return np.clip(t0 + q[:, 0] * e[0] + q[:, 1] * e[1], t0, t1)
        return line
    if name not in ("Circle", "ArcOfCircle"):
        return None
    c, x, y = _xy_of(g.Center), _xy_of(g.XAxis), _xy_of(g.YAxis)

    def arc(points: np.ndarray) -> np.ndarray:
        q = np.asarray(points, dtype=float).reshape(-1, 2) - c
        angle = np.arctan2(q[:, 0] * y[0] + q[:, 1] * y[1], q[:, 0] * x[0] + q[:, 1] * x[1])
        return nearest_arc_parameter(angle, t0, t1)
    return arc


def _closed_form(g) -> Optional[ClosedForm]:
    """The closed-form evaluator of a Part line, circle, ellipse or arc of one, or None for
    other types or when it disagrees with Part's ``value``/``getD1``/``getD2`` at a few
    parameters by more than :data:`CLOSED_FORM_TOL` of the curve's size."""
    name = type(g).__name__
    try:
        if name == "LineSegment":
            form = _line_form(g)
        elif name in ("Circle", "ArcOfCircle"):
            form = _conic_form(g, float(g.Radius), float(g.Radius))
        elif name in ("Ellipse", "ArcOfEllipse"):
            form = _conic_form(g, float(g.MajorRadius), float(g.MinorRadius))
        else:
            return None
        t = np.linspace(float(g.FirstParameter), float(g.LastParameter), 7)
        d = [g.getD2(float(u)) for u in t]
        want: Tuple[np.ndarray, ...] = tuple(np.array([_xy_of(v[k]) for v in d]) for k in range(3))
    except (AttributeError, ArithmeticError, ValueError):
        return None
    size = max(float(np.abs(want[0]).max()), float(np.abs(want[1]).max()), 1e-300)
    for order in range(3):
        got = form(t, order)
        if not (np.isfinite(got).all() and np.abs(got - want[order]).max() <= CLOSED_FORM_TOL * size):
            return None
    return form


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
        self._form = _closed_form(geometry)
        nearest = _nearest_form(geometry, self.t0, self.t1) if self._form is not None else None
        if nearest is not None:
            #: parameters of the curve points nearest to points (N, 2), in closed form (lines
            #: and circular arcs only: the attribute is absent otherwise, see metric.nearest)
            self.nearest_params = nearest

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

    def _eval(self, t: ArrayLike, order: int, vectors: Callable[[List[float]], List["FreeCAD.Vector"]]
              ) -> np.ndarray:
        """Derivative ``order`` at ``t``: the closed form when the curve has one, else Part's ``vectors``."""
        if self._form is None:
            return self._xy(t, vectors)
        arr = np.asarray(t, dtype=float)
        out = self._form(np.atleast_1d(arr).ravel(), order)
        return out[0] if arr.ndim == 0 else out.reshape(arr.shape + (2,))

    def point(self, t: ArrayLike) -> np.ndarray:
        """Point(s) ``(x, y)`` in the sketch plane at parameter(s) ``t`` (closed form or Part ``value``)."""
        return self._eval(t, 0, lambda us: list(map(self.geometry.value, us)))

    def derivative(self, t: ArrayLike) -> np.ndarray:
        """First derivative d(point)/dt at parameter(s) ``t`` (closed form or Part ``getD1``)."""
        return self._eval(t, 1, lambda us: [d[1] for d in map(self.geometry.getD1, us)])

    def second_derivative(self, t: ArrayLike) -> np.ndarray:
        """Second derivative d^2(point)/dt^2 at parameter(s) ``t`` (closed form or Part ``getD2``);
        used by projections onto the curve (e.g. the boundary-layer metric) when present."""
        return self._eval(t, 2, lambda us: [d[2] for d in map(self.geometry.getD2, us)])

    def jet(self, t: ArrayLike) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Point, first and second derivative at the parameters ``t`` (flattened), each
        ``(n, 2)``: the closed form when the curve has one, else one Part ``getD2`` per
        parameter (instead of ``value``, ``getD1`` and ``getD2``: the Newton steps of the
        curve projections, :mod:`anisomesh.metric.nearest`)."""
        us = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
        if self._form is not None:
            return self._form(us, 0), self._form(us, 1), self._form(us, 2)
        jets = list(map(self.geometry.getD2, us.tolist()))
        return tuple(np.array([[v[k].x, v[k].y] for v in jets], dtype=float).reshape(-1, 2) for k in range(3))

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
