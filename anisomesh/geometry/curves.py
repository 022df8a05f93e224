"""The numpy curves: segment, circular arc, elliptical arc, Bezier curve, (rational) B-spline.

Every curve subclasses :class:`anisomesh.geometry.base.Curve`: parameter bounds ``t0 < t1``
and vectorised ``point(t)``, ``derivative(t)`` and ``second_derivative(t)`` (shape ``(2,)``
for a scalar ``t``, ``(n, 2)`` for an array).  Constructors validate their input and raise
:class:`anisomesh.errors.GeometryError` with a message that says what is degenerate.

Parametrisations
----------------
- ``Segment(p0, p1)``: ``t`` in [0, 1], ``p0 + t (p1 - p0)``.
- ``CircularArc(center, radius, start, end)``: ``t`` is the polar angle in radians, the arc
  runs counter-clockwise from ``start`` to ``end``.  When ``end <= start`` it is taken modulo
  ``2 pi`` (so ``end`` becomes the first angle after ``start`` with the same direction);
  ``end - start == 2 pi`` is a full circle.  ``t0 = start`` and ``t1`` is the adjusted end.
- ``EllipticalArc(center, a, b, rotation, start, end)``: ``t`` is the eccentric angle,
  ``center + R(rotation) (a cos t, b sin t)``; ``start``/``end`` as for the circular arc.
- ``Bezier(control_points)``: any degree >= 1, ``t`` in [0, 1], de Casteljau.
- ``BSpline(control_points, knots, degree, weights=None)``: ``t`` in
  ``[knots[degree], knots[-degree-1]]``.  Non-clamped knot vectors (periodic or uniform
  ones) are converted by exact knot insertion (Boehm, in homogeneous coordinates) into the
  clamped curve that is identical on that range; the stored ``control_points``, ``knots`` and
  ``weights`` are the clamped ones, so the control polygon's hull bounds the valid curve.
"""
from __future__ import annotations

from typing import Optional, Sequence, Tuple

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import BSpline as _ScipyBSpline

from ..errors import GeometryError
from .base import Curve

TWO_PI = 2.0 * np.pi


def _finite_array(value: ArrayLike, what: str, shape_tail: Sequence[int] = ()) -> np.ndarray:
    """``value`` as a float array; GeometryError when it is not finite or badly shaped."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise GeometryError(f"{what} is not numeric: {value!r}") from exc
    if tuple(arr.shape[arr.ndim - len(shape_tail):]) != tuple(shape_tail) or arr.ndim < len(shape_tail):
        raise GeometryError(f"{what} must have shape (..., {', '.join(map(str, shape_tail))}), "
                            f"got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GeometryError(f"{what} contains NaN or inf: {arr.tolist()}")
    return arr


def _point2(value: ArrayLike, what: str) -> np.ndarray:
    arr = _finite_array(value, what, (2,))
    if arr.ndim != 1:
        raise GeometryError(f"{what} must be one (x, y) pair, got shape {arr.shape}")
    return arr


def _scalar(value: float, what: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise GeometryError(f"{what} is not a number: {value!r}") from exc
    if not np.isfinite(x):
        raise GeometryError(f"{what} is NaN or inf")
    return x


def _angle_range(start: float, end: float, what: str) -> tuple:
    """Normalise a counter-clockwise angle range to ``start < end <= start + 2 pi``."""
    start = _scalar(start, f"{what} start angle")
    end = _scalar(end, f"{what} end angle")
    span = end - start
    if abs(span) <= 1e-14 * max(1.0, abs(start)):
        raise GeometryError(f"{what}: start == end ({start:g} rad), the arc has no length")
    if span > TWO_PI * (1.0 + 1e-12):
        raise GeometryError(f"{what}: end - start = {span:g} rad exceeds a full turn (2 pi)")
    if span < 0.0:
        span = np.mod(span, TWO_PI)
        if span <= 1e-14:
            span = TWO_PI
    return start, start + min(span, TWO_PI)


def _fmt(p: np.ndarray) -> str:
    return f"({p[0]:.6g}, {p[1]:.6g})"


class _Curve2(Curve):
    """A numpy curve that also has a vectorised second derivative."""

    def _second_derivative(self, t: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def second_derivative(self, t: ArrayLike) -> np.ndarray:
        """Second derivative d^2(point)/dt^2 at parameter(s) ``t``."""
        return self._shape(t, self._second_derivative)

    def jet(self, t: ArrayLike) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Point, first and second derivative at the parameters ``t`` (flattened to 1-D),
        each ``(n, 2)``: what a Newton step on the curve needs, from one pass over the
        parameters where the curve can share its work (a B-spline's basis, an ellipse's
        cosines)."""
        return self._jet(np.atleast_1d(np.asarray(t, dtype=float)).ravel())

    def _jet(self, t: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self._point(t), self._derivative(t), self._second_derivative(t)


class Segment(_Curve2):
    """Straight segment from ``p0`` (t = 0) to ``p1`` (t = 1)."""

    def __init__(self, p0: ArrayLike, p1: ArrayLike):
        self.p0 = _point2(p0, "segment start point")
        self.p1 = _point2(p1, "segment end point")
        self.t0, self.t1 = 0.0, 1.0
        d = self.p1 - self.p0
        length = float(np.hypot(*d))
        if length <= 1e-14 * float(np.abs([self.p0, self.p1]).max()):  # relative: any scale
            raise GeometryError(f"zero-length segment at {_fmt(self.p0)} (length {length:.3g}, not above "
                                "1e-14 times its coordinates: below floating-point resolution there)")
        self._d = d

    def _point(self, t: np.ndarray) -> np.ndarray:
        return self.p0 + t[:, None] * self._d

    def _derivative(self, t: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self._d, (len(t), 2)).copy()

    def _second_derivative(self, t: np.ndarray) -> np.ndarray:
        return np.zeros((len(t), 2))

    def nearest_params(self, points: np.ndarray) -> np.ndarray:
        """Parameters of the segment's points nearest to ``points`` (N, 2), in closed form:
        the orthogonal projection onto the line, clamped to [0, 1]."""
        q = np.asarray(points, dtype=float).reshape(-1, 2) - self.p0
        d = self._d
        return np.clip((q[:, 0] * d[0] + q[:, 1] * d[1]) / (d[0] * d[0] + d[1] * d[1]), 0.0, 1.0)

    def describe(self) -> str:
        return f"segment {_fmt(self.p0)} -> {_fmt(self.p1)}"

    __repr__ = describe


class EllipticalArc(_Curve2):
    """Arc of the ellipse ``center + R(rotation) (a cos t, b sin t)``, ``t`` from start to end (CCW).

    ``a`` is the semi-axis along the direction ``rotation`` (radians), ``b`` the other one.
    """

    _kind = "elliptical arc"

    def __init__(self, center: ArrayLike, a: float, b: float, rotation: float,
                 start: float, end: float):
        self.center = _point2(center, f"{self._kind} centre")
        self.a = _scalar(a, f"{self._kind} semi-axis a")
        self.b = _scalar(b, f"{self._kind} semi-axis b")
        if self.a <= 0.0 or self.b <= 0.0:
            raise GeometryError(f"{self._kind} at {_fmt(self.center)}: semi-axes must be > 0, "
                                f"got a={self.a:g}, b={self.b:g}")
        self.rotation = _scalar(rotation, f"{self._kind} rotation")
        self.t0, self.t1 = _angle_range(start, end, f"{self._kind} at {_fmt(self.center)}")
        c, s = np.cos(self.rotation), np.sin(self.rotation)
        # columns: image of the unit x and y axes, scaled by the semi-axes
        self._ax = np.array([self.a * c, self.a * s])
        self._bx = np.array([-self.b * s, self.b * c])

    def _point(self, t: np.ndarray) -> np.ndarray:
        return self.center + np.cos(t)[:, None] * self._ax + np.sin(t)[:, None] * self._bx

    def _derivative(self, t: np.ndarray) -> np.ndarray:
        return -np.sin(t)[:, None] * self._ax + np.cos(t)[:, None] * self._bx

    def _second_derivative(self, t: np.ndarray) -> np.ndarray:
        return -np.cos(t)[:, None] * self._ax - np.sin(t)[:, None] * self._bx

    def _jet(self, t: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        cos, sin = np.cos(t)[:, None], np.sin(t)[:, None]
        return (self.center + cos * self._ax + sin * self._bx, -sin * self._ax + cos * self._bx,
                -cos * self._ax - sin * self._bx)

    def describe(self) -> str:
        return (f"{self._kind}, centre {_fmt(self.center)}, a={self.a:.6g}, b={self.b:.6g}, "
                f"rotation={self.rotation:.6g}, t in [{self.t0:.6g}, {self.t1:.6g}]")

    __repr__ = describe


class CircularArc(EllipticalArc):
    """Arc of the circle ``center + radius (cos t, sin t)``, ``t`` from start to end (CCW)."""

    _kind = "circular arc"

    def __init__(self, center: ArrayLike, radius: float, start: float, end: float):
        r = _scalar(radius, "circular arc radius")
        if r <= 0.0:
            raise GeometryError(f"circular arc at {_fmt(_point2(center, 'circular arc centre'))}: "
                                f"radius must be > 0, got {r:g}")
        super().__init__(center, r, r, 0.0, start, end)
        self.radius = r

    def nearest_params(self, points: np.ndarray) -> np.ndarray:
        """Parameters of the arc's points nearest to ``points`` (N, 2), in closed form
        (:func:`nearest_arc_parameter` of their polar angles about the centre)."""
        q = np.asarray(points, dtype=float).reshape(-1, 2) - self.center
        return nearest_arc_parameter(np.arctan2(q[:, 1], q[:, 0]), self.t0, self.t1)

    def describe(self) -> str:
        full = " (full circle)" if self.t1 - self.t0 >= TWO_PI * (1 - 1e-12) else ""
        return (f"circular arc, centre {_fmt(self.center)}, r={self.radius:.6g}, "
                f"t in [{self.t0:.6g}, {self.t1:.6g}]{full}")

    __repr__ = describe


def nearest_arc_parameter(angle: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """The parameter in ``[t0, t1]`` (an angle range of at most 2 pi) of the point of a
    circular arc nearest to the points at the polar ``angle`` about its centre: the angle
    taken into ``[t0, t0 + 2 pi)``, or past the end the nearer end along the circle (the
    distance to a point of the circle grows with the angle between them).  The centre itself
    takes the angle its ``arctan2`` gives."""
    t = t0 + np.mod(angle - t0, TWO_PI)
    return np.where(t > t1, np.where(t - t1 <= t0 + TWO_PI - t, t1, t0), t)


def _de_casteljau(ctrl: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points of the Bezier curve with control points ``ctrl`` (m, d) at ``t`` (n,): (n, d)."""
    work = np.broadcast_to(ctrl, (len(t),) + ctrl.shape).copy()
    s, u = (1.0 - t)[:, None, None], t[:, None, None]
    for _ in range(len(ctrl) - 1):
        work = s * work[:, :-1] + u * work[:, 1:]
    return work[:, 0]


class Bezier(_Curve2):
    """Bezier curve of any degree >= 1 (``len(control_points) - 1``), ``t`` in [0, 1]."""

    def __init__(self, control_points: ArrayLike):
        ctrl = _finite_array(control_points, "Bezier control points", (2,))
        if ctrl.ndim != 2 or len(ctrl) < 2:
            raise GeometryError(f"a Bezier curve needs at least 2 control points, got {ctrl.shape}")
        scale = float(np.abs(ctrl).max())  # relative to the coordinates: any scale
        if float(np.ptp(ctrl, axis=0).max()) <= 1e-14 * scale:
            raise GeometryError(f"Bezier control points all coincide at {_fmt(ctrl[0])}: "
                                "the curve is a point")
        self.control_points = ctrl
        self.degree = len(ctrl) - 1
        self.t0, self.t1 = 0.0, 1.0
        n = self.degree
        self._d1 = n * np.diff(ctrl, axis=0)
        self._d2 = (n - 1) * np.diff(self._d1, axis=0) if n >= 2 else np.zeros((1, 2))

    def _point(self, t: np.ndarray) -> np.ndarray:
        return _de_casteljau(self.control_points, t)

    def _derivative(self, t: np.ndarray) -> np.ndarray:
        return _de_casteljau(self._d1, t)

    def _second_derivative(self, t: np.ndarray) -> np.ndarray:
        return _de_casteljau(self._d2, t)

    def _jet(self, t: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One de Casteljau pass: its last three points give the derivatives (the point is
        the same as :meth:`_point`'s, bit for bit)."""
        n = self.degree
        s, u = (1.0 - t)[:, None, None], t[:, None, None]
        work = np.broadcast_to(self.control_points, (len(t),) + self.control_points.shape).copy()
        for _ in range(n - 2):
            work = s * work[:, :-1] + u * work[:, 1:]
        if n == 1:
            d2 = np.zeros((len(t), 2))
        else:
            d2 = n * (n - 1) * (work[:, 2] - 2.0 * work[:, 1] + work[:, 0])
            work = s * work[:, :-1] + u * work[:, 1:]
        d1 = n * (work[:, 1] - work[:, 0])
        return (s * work[:, :-1] + u * work[:, 1:])[:, 0], d1, d2

    def describe(self) -> str:
        return (f"Bezier curve of degree {self.degree}, {_fmt(self.control_points[0])} -> "
                f"{_fmt(self.control_points[-1])}")

    __repr__ = describe


def _insert_knot(knots: np.ndarray, ctrl: np.ndarray, p: int, u: float):
    """Boehm insertion of knot ``u`` once; ``ctrl`` (n, d) in homogeneous coordinates."""
    k = int(np.searchsorted(knots, u, side="right")) - 1
    new = np.empty((len(ctrl) + 1, ctrl.shape[1]))
    new[: k - p + 1] = ctrl[: k - p + 1]
    new[k + 1:] = ctrl[k:]
    for i in range(k - p + 1, k + 1):
        alpha = (u - knots[i]) / (knots[i + p] - knots[i])
        new[i] = (1.0 - alpha) * ctrl[i - 1] + alpha * ctrl[i]
    return np.insert(knots, k + 1, u), new


def _clamp_left(knots: np.ndarray, ctrl: np.ndarray, p: int):
    """Clamped knots/control points equal to the curve on ``[knots[p], ...)``.

    Inserts ``a = knots[p]`` until its multiplicity is at least ``p``; the basis functions
    that vanish on ``[a, ...)`` are then dropped and ``a`` is repeated ``p + 1`` times.
    """
    a = knots[p]
    while np.count_nonzero(knots == a) < p:
        knots, ctrl = _insert_knot(knots, ctrl, p, a)
    j = int(np.searchsorted(knots, a, side="left"))
    m = int(np.count_nonzero(knots == a))
    return np.concatenate([[a] * (p + 1), knots[j + m:]]), ctrl[j + m - p - 1:]


def _derivative_coefficients(knots: np.ndarray, coef: np.ndarray, p: int):
    """Knots and coefficients of the derivative of a degree-``p`` spline (degree ``p - 1``).

    ``p (c[i+1] - c[i]) / (t[i+p+1] - t[i+1])``; a zero denominator belongs to a basis
    function that vanishes identically, so its coefficient is 0 (scipy's own ``derivative``
    refuses repeated interior knots instead).
    """
    den = knots[p + 1: len(coef) + p] - knots[1: len(coef)]
    safe = np.where(den > 0, den, 1.0)
    d = p * np.diff(coef, axis=0) / safe[:, None]
    d[den <= 0] = 0.0
    return knots[1:-1], d


class BSpline(_Curve2):
    """B-spline curve, rational when ``weights`` are given; ``t`` in [knots[p], knots[-p-1]].

    ``knots`` must be non-decreasing with ``len(control_points) + degree + 1`` entries and
    interior multiplicities <= degree.  A knot of multiplicity ``degree`` joins two pieces
    with only C0 continuity; it is accepted when the tangent direction is continuous there
    and rejected (corner) otherwise.  Evaluation: scipy's B-spline on the homogeneous
    coordinates ``(w x, w y, w)``; the rational derivatives follow by the quotient rule.
    """

    def __init__(self, control_points: ArrayLike, knots: ArrayLike, degree: int,
                 weights: Optional[ArrayLike] = None):
        ctrl = _finite_array(control_points, "B-spline control points", (2,))
        if ctrl.ndim != 2:
            raise GeometryError(f"B-spline control points must have shape (n, 2), got {ctrl.shape}")
        try:
            p = int(degree)
        except (TypeError, ValueError) as exc:
            raise GeometryError(f"B-spline degree is not an integer: {degree!r}") from exc
        if p != degree or p < 1:
            raise GeometryError(f"B-spline degree must be an integer >= 1, got {degree!r}")
        n = len(ctrl)
        if n < p + 1:
            raise GeometryError(f"a degree-{p} B-spline needs at least {p + 1} control points, got {n}")
        knots = _finite_array(knots, "B-spline knot vector")
        if knots.ndim != 1 or len(knots) != n + p + 1:
            raise GeometryError(f"bad B-spline knot vector: length {knots.size}, expected "
                                f"n_ctrl + degree + 1 = {n + p + 1}")
        if np.any(np.diff(knots) < 0):
            raise GeometryError(f"bad B-spline knot vector: not non-decreasing: {knots.tolist()}")
        if not knots[p] < knots[n]:
            raise GeometryError(f"bad B-spline knot vector: empty parameter range "
                                f"[knots[{p}], knots[{n}]] = [{knots[p]:g}, {knots[n]:g}]")
        if weights is None:
            w = np.ones(n)
            self.rational = False
        else:
            w = _finite_array(weights, "B-spline weights")
            if w.shape != (n,):
                raise GeometryError(f"B-spline weights: expected {n} values, got shape {w.shape}")
            if np.any(w <= 0):
                raise GeometryError(f"B-spline weights must be > 0, got {w.tolist()}")
            self.rational = not np.all(w == w[0])
        inner = knots[(knots > knots[p]) & (knots < knots[n])]
        if len(inner):
            _, counts = np.unique(inner, return_counts=True)
            if counts.max() > p:
                raise GeometryError(f"bad B-spline knot vector: an interior knot has multiplicity "
                                    f"{counts.max()} > degree {p} (the curve would be broken)")
        scale = float(np.abs(ctrl).max())  # relative to the coordinates: any scale
        if float(np.ptp(ctrl, axis=0).max()) <= 1e-14 * scale:
            raise GeometryError(f"B-spline control points all coincide at {_fmt(ctrl[0])}: "
                                "the curve is a point")
        hom = np.hstack([ctrl * w[:, None], w[:, None]])
        knots, hom = _clamp_left(knots, hom, p)
        rk, rh = _clamp_left(-knots[::-1], hom[::-1], p)
        knots, hom = -rk[::-1], rh[::-1]
        knots = knots + 0.0  # no negative zeros from the reflection
        self.degree = p
        self.knots = knots
        self.weights = hom[:, 2].copy()
        self.control_points = hom[:, :2] / hom[:, 2:3]
        self.t0, self.t1 = float(knots[p]), float(knots[-p - 1])
        self._h = _ScipyBSpline(knots, hom, p)
        k1, c1 = _derivative_coefficients(knots, hom, p)
        self._h1 = _ScipyBSpline(k1, c1, p - 1)
        self._h2 = _ScipyBSpline(*_derivative_coefficients(k1, c1, p - 1), p - 2) if p >= 2 else None
        self._check_c0_knots()

    def _check_c0_knots(self) -> None:
        """Reject a corner at an interior knot of multiplicity ``degree``."""
        p, knots = self.degree, self.knots
        vals, counts = np.unique(knots[p + 1: len(knots) - p - 1], return_counts=True)
        for u in vals[counts == p]:
            span = 1e-9 * (self.t1 - self.t0)
            left = self._derivative(np.array([u - span]))[0]
            right = self._derivative(np.array([u + span]))[0]
            nl, nr = np.hypot(*left), np.hypot(*right)
            if nl == 0 or nr == 0 or np.dot(left, right) < nl * nr * np.cos(1e-6):
                pt = self._point(np.array([u]))[0]
                raise GeometryError(f"B-spline has a corner (tangent jump) at knot t={u:g}, "
                                    f"point {_fmt(pt)}: split it into two curves there")

    def breaks(self) -> np.ndarray:
        """The distinct interior knots: the curve is only C^(degree - multiplicity) there."""
        knots = self.knots
        return np.unique(knots[(knots > self.t0) & (knots < self.t1)])

    def _point(self, t: np.ndarray) -> np.ndarray:
        h = self._h(t)
        return h[:, :2] / h[:, 2:3]

    def _derivative(self, t: np.ndarray) -> np.ndarray:
        h, h1 = self._h(t), self._h1(t)
        w = h[:, 2:3]
        return (h1[:, :2] - h1[:, 2:3] * (h[:, :2] / w)) / w

    def _second_derivative(self, t: np.ndarray) -> np.ndarray:
        return self._jet(t)[2]

    def _jet(self, t: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The homogeneous spline and its two derivatives evaluated once each (the same
        arithmetic as :meth:`_point` and :meth:`_derivative`, so the same bits)."""
        h, h1 = self._h(t), self._h1(t)
        h2 = np.zeros((len(t), 3)) if self._h2 is None else self._h2(t)
        w, w1, w2 = h[:, 2:3], h1[:, 2:3], h2[:, 2:3]
        c = h[:, :2] / w
        c1 = (h1[:, :2] - w1 * c) / w
        return c, c1, (h2[:, :2] - 2.0 * w1 * c1 - w2 * c) / w

    def describe(self) -> str:
        kind = "rational B-spline" if self.rational else "B-spline"
        a, b = self._point(np.array([self.t0, self.t1]))
        return f"{kind} of degree {self.degree}, {len(self.control_points)} poles, {_fmt(a)} -> {_fmt(b)}"

    __repr__ = describe
