"""Generic, vectorised operations on any protocol curve (``point``, ``derivative``, ``t0``, ``t1``).

Nothing here needs more than the curve protocol, so the same functions serve the numpy
curves and the FreeCAD-backed ones.  Integrals use composite Gauss-Legendre quadrature on
panels that are bisected adaptively where the 8-point rule and its two halves disagree, so
kinks of the integrand (a metric built from a distance, say) are resolved locally.

A *metric* is a callable ``(N, 2) points -> (N, 2, 2)`` of SPD tensors; the metric length of
a curve piece is ``int sqrt(c'(t)^T M(c(t)) c'(t)) dt``.
"""
from __future__ import annotations

from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq, minimize_scalar

from ..errors import GeometryError

Metric = Callable[[np.ndarray], np.ndarray]
#: a function of parameters ``t`` and the index of the piece each belongs to
PieceFn = Callable[[np.ndarray, np.ndarray], np.ndarray]

_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
_GL_X = 0.5 * (_GL_X + 1.0)  # nodes on [0, 1]
_GL_W = 0.5 * _GL_W


def _bounds(curve, ta: Optional[float], tb: Optional[float]) -> Tuple[float, float]:
    return (float(curve.t0) if ta is None else float(ta),
            float(curve.t1) if tb is None else float(tb))


def _speed(curve, t: np.ndarray) -> np.ndarray:
    d = np.asarray(curve.derivative(t), dtype=float).reshape(-1, 2)
    return np.hypot(d[:, 0], d[:, 1])


def _start_panels(curve, ta: float, tb: float, n: int) -> np.ndarray:
    """Initial panel ends on ``[ta, tb]``: ``n`` equal panels, also cut at the curve's
    ``breaks()`` (knots) inside the range, so that no Gauss rule spans a derivative jump
    (an 8-point rule across a knot of a quadratic B-spline is off by ~1e-6 relative, and
    bisection does not notice when both halves err alike)."""
    edges = np.linspace(ta, tb, max(1, int(n)) + 1)
    breaks = getattr(curve, "breaks", None)
    if breaks is None:
        return edges
    inner = np.asarray(breaks(), dtype=float).reshape(-1)
    inner = inner[(inner > ta) & (inner < tb)]
    return np.unique(np.concatenate([edges, inner])) if len(inner) else edges


def _panels(fn: Callable[[np.ndarray], np.ndarray], edges: np.ndarray,
            rtol: float) -> Tuple[np.ndarray, np.ndarray]:
    """Adaptive composite quadrature of ``fn`` from the panels between ``edges`` (increasing,
    from ``ta`` to ``tb``): :func:`_pieces_panels` of one piece.  Returns the panel break
    points (sorted, from ``ta`` to ``tb``) and the integral over each panel."""
    br, v = _pieces_panels(lambda t, owner: fn(t), [edges], np.array([float(edges[-1] - edges[0])]), rtol)
    return br[0], v[0]


def arc_length(curve, ta: Optional[float] = None, tb: Optional[float] = None) -> float:
    """Euclidean length of ``curve`` between parameters ``ta`` and ``tb`` (signed: ta > tb gives < 0).

    Adaptive composite Gauss-Legendre; about 1e-12 relative for smooth curves.
    """
    ta, tb = _bounds(curve, ta, tb)
    if ta == tb:
        return 0.0
    if ta > tb:
        return -arc_length(curve, tb, ta)
    _, v = _panels(lambda t: _speed(curve, t), _start_panels(curve, ta, tb, 4), 1e-13)
    return float(np.sum(v))


def metric_length(curve, metric: Metric, ta: Optional[float] = None, tb: Optional[float] = None,
                  n: int = 8, rtol: float = 1e-9) -> float:
    """Length of the curve piece in the metric: ``int_ta^tb sqrt(c'^T M(c) c') dt`` (signed).

    ``n`` is the number of starting panels, bisected adaptively until the piece's integral is
    accurate to ``rtol`` (relative).
    """
    ta, tb = _bounds(curve, ta, tb)
    if ta == tb:
        return 0.0
    if ta > tb:
        return -metric_length(curve, metric, tb, ta, n, rtol)
    speed = _PieceSpeed([curve], metric)
    _, v = _panels(lambda t: speed(t, np.zeros(len(t), dtype=np.int64)), _start_panels(curve, ta, tb, n), rtol)
    return float(np.sum(v))


def split_by_metric_length(curve, metric: Metric, ta: Optional[float] = None,
                           tb: Optional[float] = None, target: float = 1.0,
                           rtol: float = 1e-9) -> np.ndarray:
    """Parameters cutting ``[ta, tb]`` into pieces of equal metric length close to ``target``.

    Returns a sorted array that starts with ``ta`` and ends with ``tb``:
    ``n = max(1, round(L / target))`` pieces, ``L`` the metric length.  One piece of
    :func:`split_pieces_by_metric_length`, which has the method.
    """
    return split_pieces_by_metric_length([(curve, *_bounds(curve, ta, tb))], metric, target, rtol)[0]


def split_pieces_by_metric_length(pieces: Sequence[Tuple[object, float, float]], metric: Metric,
                                  target: float = 1.0, rtol: float = 1e-9) -> List[np.ndarray]:
    """:func:`split_by_metric_length` of many curve pieces ``(curve, ta, tb)`` at once.

    The metric length of each piece is integrated by adaptive Gauss-Legendre panels (each
    piece to ``rtol`` of its own integral); the cut parameters are the roots of
    ``cumulative metric length(t) = k L / n``, solved for all ``k`` and all pieces at once by
    a bracketed Newton iteration (bisection whenever Newton leaves the bracket) inside the
    quadrature panel that holds each root; a piece stops once all its roots are converged.
    All pieces share each round's evaluations (curve by curve, one metric call): piece by
    piece, the calls and their fixed costs were a quarter of the bench's curves case.
    """
    if not target > 0:
        raise ValueError(f"target metric length must be > 0, got {target}")
    for _, ta, tb in pieces:
        if not ta < tb:
            raise ValueError(f"split_by_metric_length needs ta < tb, got [{ta}, {tb}]")
    k = len(pieces)
    if not k:
        return []
    ta = np.array([float(p[1]) for p in pieces])
    tb = np.array([float(p[2]) for p in pieces])
    speed = _PieceSpeed([p[0] for p in pieces], metric)
    br, v = _pieces_panels(speed, [_start_panels(p[0], p[1], p[2], 8) for p in pieces], tb - ta, rtol)
    t, start, base, goal, lo, hi, owner = _root_starts(br, v, target)
    active = np.zeros(k, dtype=bool)
    active[owner] = True
    width = np.abs(tb - ta)
    for _ in range(60):
        idx = np.flatnonzero(active[owner])
        if not len(idx):
            break
        o, ti = owner[idx], t[idx]
        g = base[idx] + _gl_rows(speed, start[idx], ti, o)[0] - goal[idx]
        dg = speed(ti, o)
        lo[idx] = np.where(g < 0, ti, lo[idx])
        hi[idx] = np.where(g > 0, ti, hi[idx])
        step = np.where(dg > 0, g / np.where(dg > 0, dg, 1.0), 0.0)
        new = ti - step
        # a step that rounds to nothing lands on the bracket end just set to t: that root is
        # converged, not out (bisecting it sent it back from the far end, ~25 more rounds)
        out = ~((new >= lo[idx]) & (new <= hi[idx])) | (dg <= 0)
        new = np.where(out, 0.5 * (lo[idx] + hi[idx]), new)
        moved = np.abs(new - ti)
        t[idx] = new
        still = moved > 4 * np.finfo(float).eps * np.maximum(np.abs(new), width[o])
        active[o] = False
        active[o[still]] = True
    return [np.concatenate([[ta[i]], np.sort(t[owner == i]), [tb[i]]]) for i in range(k)]


class _PieceSpeed:
    """``sqrt(c'^T M(c) c')`` at parameters ``t`` of pieces ``owner`` of the curves
    ``curves[owner]``: points and derivatives curve by curve, one metric call."""

    def __init__(self, curves: Sequence, metric: Metric):
        self.metric = metric
        self.distinct: List = []
        ids: Dict[int, int] = {}
        for c in curves:
            if id(c) not in ids:
                ids[id(c)] = len(self.distinct)
                self.distinct.append(c)
        self.group = np.array([ids[id(c)] for c in curves], dtype=np.int64)

    def __call__(self, t: np.ndarray, owner: np.ndarray) -> np.ndarray:
        g = self.group[owner]
        p, d = np.empty((len(t), 2)), np.empty((len(t), 2))
        for j, curve in enumerate(self.distinct):
            sel = np.flatnonzero(g == j) if len(self.distinct) > 1 else np.arange(len(t))
            if len(sel):
                p[sel] = np.asarray(curve.point(t[sel]), dtype=float).reshape(-1, 2)
                d[sel] = np.asarray(curve.derivative(t[sel]), dtype=float).reshape(-1, 2)
        m = np.asarray(self.metric(p), dtype=float).reshape(-1, 2, 2)
        x, y = d[:, 0], d[:, 1]
        q = m[:, 0, 0] * x * x + (m[:, 0, 1] + m[:, 1, 0]) * x * y + m[:, 1, 1] * y * y
        return np.sqrt(np.maximum(q, 0.0))


def _gl_rows(speed: PieceFn, a: np.ndarray, b: np.ndarray, owner: np.ndarray):
    """8-point Gauss-Legendre integrals of ``speed`` and ``|speed|`` over ``[a_i, b_i]`` of
    pieces ``owner``; each row summed on its own (a matrix-vector product's sums depend on
    the rows around them in OpenBLAS, so a batch of other pieces would move the bits)."""
    h = b - a
    t = a[:, None] + h[:, None] * _GL_X[None, :]
    f = speed(t.ravel(), np.repeat(owner, len(_GL_X))).reshape(t.shape)
    return h * (f * _GL_W).sum(axis=1), np.abs(h) * (np.abs(f) * _GL_W).sum(axis=1)


def _pieces_panels(speed: PieceFn, starts: List[np.ndarray], width: np.ndarray, rtol: float,
                   max_panels: int = 1 << 14) -> Tuple[List[np.ndarray], List[np.ndarray]]:
    """Adaptive composite Gauss-Legendre quadrature of ``speed(t, piece)`` over many pieces at
    once: piece i starts from the panel ends ``starts[i]`` (``width[i]`` = tb - ta); a panel
    is accepted when its 8-point value and the sum over its halves agree to ``rtol`` times the
    integral of ``|speed|`` over its piece, pro rata of the panel's width, otherwise halved
    (at most ``max_panels`` panels per piece).  Per piece the break points and the panel
    integrals."""
    k = len(starts)
    owner = np.concatenate([np.full(len(e) - 1, i) for i, e in enumerate(starts)]).astype(np.int64)
    a = np.concatenate([e[:-1] for e in starts])
    b = np.concatenate([e[1:] for e in starts])
    whole, mass = _gl_rows(speed, a, b, owner)
    scale = np.bincount(owner, mass, minlength=k)
    count = np.zeros(k, dtype=np.int64)
    done_a, done_v, done_o = [], [], []
    while len(a):
        m = 0.5 * (a + b)
        both = np.concatenate([owner, owner])
        halves, hmass = _gl_rows(speed, np.concatenate([a, m]), np.concatenate([m, b]), both)
        left, right = halves[: len(a)], halves[len(a):]
        scale = np.maximum(scale, np.bincount(both, hmass, minlength=k))
        ok = np.abs(left + right - whole) <= rtol * scale[owner] * (b - a) / width[owner]
        ok |= (count + 2 * np.bincount(owner, minlength=k) > max_panels)[owner]
        count += 2 * np.bincount(owner[ok], minlength=k)
        done_a += [a[ok], m[ok]]
        done_v += [left[ok], right[ok]]
        done_o += [owner[ok], owner[ok]]
        bad = ~ok
        a, b = np.concatenate([a[bad], m[bad]]), np.concatenate([m[bad], b[bad]])
        owner = np.concatenate([owner[bad], owner[bad]])
        whole = np.concatenate([left[bad], right[bad]])
    lo, v, o = np.concatenate(done_a), np.concatenate(done_v), np.concatenate(done_o)
    order = np.lexsort((lo, o))
    lo, v, o = lo[order], v[order], o[order]
    cut = np.searchsorted(o, np.arange(k + 1))
    br = [np.concatenate([lo[cut[i]:cut[i + 1]], [starts[i][-1]]]) for i in range(k)]
    return br, [v[cut[i]:cut[i + 1]] for i in range(k)]


def _root_starts(br: List[np.ndarray], v: List[np.ndarray], target: float):
    """The cut parameters' Newton starts for every piece (break points ``br[i]``, panel
    integrals ``v[i]``), concatenated: ``(t, panel start, cumulative length there, goal,
    bracket lo, bracket hi, piece)``; ``n = max(1, round(L / target))`` parts per piece, the
    k-th root in the panel holding ``k L / n``, started by linear interpolation in it."""
    parts = []
    for i, (b, w) in enumerate(zip(br, v)):
        cum = np.concatenate([[0.0], np.cumsum(w)])
        total = float(cum[-1])
        n = max(1, int(round(total / target)))
        goal = total * np.arange(1, n) / n
        k = np.clip(np.searchsorted(cum, goal, side="right") - 1, 0, len(w) - 1)
        lo, hi, base = b[k].copy(), b[k + 1].copy(), cum[k]
        t = lo + (hi - lo) * np.clip((goal - base) / np.where(w[k] > 0, w[k], 1.0), 0.0, 1.0)
        parts.append((t, b[k], base, goal, lo, hi, np.full(len(t), i, dtype=np.int64)))
    return tuple(np.concatenate([p[j] for p in parts]) for j in range(7))


def equidistant_parameter(curve, ta: float, tb: float, pa: ArrayLike, Ma: ArrayLike,
                          pb: ArrayLike, Mb: ArrayLike) -> float:
    """Parameter ``t`` in (ta, tb) with ``d_a(c(t)) = d_b(c(t))``, ``d_v(q)^2 = (q-v)^T M_v (q-v)``.

    The difference ``d_a^2 - d_b^2`` is negative at ``ta`` and positive at ``tb`` when
    ``c(ta) = pa`` and ``c(tb) = pb``; Brent's method finds the root.  When the signs do not
    differ at the ends, the first sign change on a 64-interval sampling is bracketed instead.
    """
    pa, pb = np.asarray(pa, dtype=float), np.asarray(pb, dtype=float)
    Ma, Mb = np.asarray(Ma, dtype=float), np.asarray(Mb, dtype=float)

    def f(t):
        q = np.asarray(curve.point(t), dtype=float).reshape(-1, 2)
        da, db = q - pa, q - pb
        return np.einsum("ni,ij,nj->n", da, Ma, da) - np.einsum("ni,ij,nj->n", db, Mb, db)

    lo, hi = float(ta), float(tb)
    fa, fb = f(lo)[0], f(hi)[0]
    if fa == 0.0:
        return lo
    if fb == 0.0:
        return hi
    if np.sign(fa) == np.sign(fb):
        ts = np.linspace(lo, hi, 65)
        vals = f(ts)
        change = np.nonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))[0]
        if not len(change):
            raise GeometryError(f"no point of the curve on [{lo:g}, {hi:g}] is equidistant "
                                f"from {pa.tolist()} and {pb.tolist()} in their metrics")
        lo, hi = ts[change[0]], ts[change[0] + 1]
    return float(brentq(lambda t: f(t)[0], lo, hi, xtol=1e-15 * max(1.0, abs(lo), abs(hi)),
                        rtol=4 * np.finfo(float).eps, maxiter=200))


def sample(curve, ta: Optional[float] = None, tb: Optional[float] = None, n: int = 64) -> np.ndarray:
    """``n + 1`` points of the curve at equally spaced parameters from ``ta`` to ``tb``: (n+1, 2)."""
    ta, tb = _bounds(curve, ta, tb)
    return np.asarray(curve.point(np.linspace(ta, tb, int(n) + 1)), dtype=float).reshape(-1, 2)


def tangent_angles(curve, t: np.ndarray) -> np.ndarray:
    """Unwrapped direction angles (radians) of ``c'(t)`` at increasing parameters ``t``."""
    d = np.asarray(curve.derivative(t), dtype=float).reshape(-1, 2)
    return np.unwrap(np.arctan2(d[:, 1], d[:, 0]))


def cumulative_turning(curve, ta: float, tb: float, n: int = 256) -> Tuple[np.ndarray, np.ndarray]:
    """Parameters (n+1,) and the absolute tangent turning accumulated from ``ta`` (radians)."""
    t = np.linspace(float(ta), float(tb), int(n) + 1)
    ang = tangent_angles(curve, t)
    return t, np.concatenate([[0.0], np.cumsum(np.abs(np.diff(ang)))])


def turning_angle(curve, ta: Optional[float] = None, tb: Optional[float] = None, n: int = 256) -> float:
    """Total absolute turning of the tangent between ``ta`` and ``tb`` (radians).

    Sum of ``|delta angle|`` of the tangent over ``n`` equal parameter steps: exact where the
    curvature keeps its sign within a step (a full circle gives 2 pi).
    """
    ta, tb = _bounds(curve, ta, tb)
    return float(cumulative_turning(curve, ta, tb, n)[1][-1])


def project(curve, xy: ArrayLike, ta: Optional[float] = None, tb: Optional[float] = None,
            n: int = 256):
    """Parameter in [ta, tb] of the point of the curve closest to ``xy``.

    ``xy`` (2,) gives a float, (m, 2) an array.  Dense sampling picks the closest of ``n + 1``
    samples; on the two neighbouring parameter steps, the root of ``(c - xy) . c'`` (Brent)
    refines it when it brackets a minimum, else a bounded scalar minimisation of the squared
    distance (the closest point is then an end of the range).
    """
    ta, tb = _bounds(curve, ta, tb)
    q = np.asarray(xy, dtype=float)
    pts = np.atleast_2d(q)
    t = np.linspace(ta, tb, int(n) + 1)
    s = np.asarray(curve.point(t), dtype=float).reshape(-1, 2)
    out = np.empty(len(pts))
    for k, p in enumerate(pts):
        i = int(np.argmin(np.sum((s - p) ** 2, axis=1)))
        lo, hi = t[max(i - 1, 0)], t[min(i + 1, len(t) - 1)]

        def d2(u, p=p):
            c = np.asarray(curve.point(u), dtype=float).reshape(2)
            return float(np.sum((c - p) ** 2))

        def slope(u, p=p):  # half the derivative of d2: (c - p) . c'
            c = np.asarray(curve.point(u), dtype=float).reshape(2)
            return float(np.dot(c - p, np.asarray(curve.derivative(u), dtype=float).reshape(2)))

        if slope(lo) <= 0.0 <= slope(hi):  # brackets a minimum: the slope root is exact
            best = brentq(slope, lo, hi, xtol=1e-15 * max(1.0, abs(lo), abs(hi)),
                          rtol=4 * np.finfo(float).eps)
        else:
            res = minimize_scalar(d2, bounds=(lo, hi), method="bounded",
                                  options={"xatol": 1e-12 * max(1.0, abs(tb - ta))})
            best = min((float(res.x), lo, hi), key=d2)
        out[k] = best
    return float(out[0]) if q.ndim == 1 else out


def green_area(curve, ta: Optional[float] = None, tb: Optional[float] = None,
               origin: ArrayLike = (0.0, 0.0)) -> float:
    """``1/2 int (x dy - y dx)`` along the curve from ``ta`` to ``tb``, coordinates relative to ``origin``.

    Summed with sign over a closed, counter-clockwise boundary this is the enclosed area
    (Green's theorem); the origin only serves precision (use a point near the curves).
    """
    ta, tb = _bounds(curve, ta, tb)
    if ta == tb:
        return 0.0
    if ta > tb:
        return -green_area(curve, tb, ta, origin)
    o = np.asarray(origin, dtype=float)

    def fn(t: np.ndarray) -> np.ndarray:
        p = np.asarray(curve.point(t), dtype=float).reshape(-1, 2) - o
        d = np.asarray(curve.derivative(t), dtype=float).reshape(-1, 2)
        return 0.5 * (p[:, 0] * d[:, 1] - p[:, 1] * d[:, 0])

    _, v = _panels(fn, _start_panels(curve, ta, tb, 4), 1e-13)
    return float(np.sum(v))


def describe(curve) -> str:
    """Short description of a curve for messages: its ``describe()`` or its type name."""
    fn = getattr(curve, "describe", None)
    return fn() if callable(fn) else type(curve).__name__
