"""Accuracy per node: P1 interpolation error of analytic functions with sharp layers.

For each function the interpolation metric is built from its exact Hessian,
``M = c |H|`` (``|H|``: eigenvalues replaced by their absolute values, then clamped to sizes
in ``[H_MIN, H_MAX]``), with ``c`` found by bisection so that the metric's expected count
``int sqrt(det M) dA / (sqrt(3)/4)`` over the unit square equals the requested count.  That
metric is what every mesher gets.  On each mesh the error ``e = u - I_h u`` of the P1
interpolant is integrated per triangle with a 36-point collapsed Gauss rule (exact to degree
11): ``L2 = ||e||``, ``H1 = |e|_1`` (seminorm, with the exact gradient).  For P1 on a mesh
adapted to the Hessian, ``L2 ~ 1/N`` and ``H1 ~ 1/sqrt(N)`` in the node count ``N``, so the
suite reports ``L2*N`` and ``H1*sqrt(N)``: smaller is more accurate per node.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Dict, List, Tuple

import numpy as np

from anisomesh.metric.tensors import join

H_MIN, H_MAX = 1e-4, 0.25
SQ3_4 = np.sqrt(3.0) / 4.0


@dataclass
class Analytic:
    """A function on the unit square with its exact gradient and Hessian (vectorised on (N,2))."""

    name: str
    describe: str
    value: Callable[[np.ndarray], np.ndarray]
    gradient: Callable[[np.ndarray], np.ndarray]
    hessian: Callable[[np.ndarray], np.ndarray]


def _atan_front(alpha: float = 50.0, r0: float = 0.7, x0=(-0.2, -0.2)) -> Analytic:
    c = np.asarray(x0, dtype=float)

    def parts(p):
        d = p - c
        r = np.hypot(d[:, 0], d[:, 1])
        n = d / r[:, None]
        s = alpha * (r - r0)
        return r, n, s, alpha / (1 + s * s), -2 * alpha * alpha * s / (1 + s * s) ** 2

    def hess(p):
        r, n, s, g, gg = parts(p)
        nn = n[:, :, None] * n[:, None, :]
        return gg[:, None, None] * nn + (g / r)[:, None, None] * (np.eye(2) - nn)

    return Analytic("atan_front", f"atan({alpha:g}(|x-x0|-{r0:g})), x0={tuple(x0)}",
                    lambda p: np.arctan(alpha * (np.hypot(*(p - c).T) - r0)),
                    lambda p: parts(p)[3][:, None] * parts(p)[1], hess)


def _exp_layer(eps: float = 0.01) -> Analytic:
    def hess(p):
        out = np.zeros((len(p), 2, 2))
        out[:, 0, 0] = np.exp(-p[:, 0] / eps) / eps ** 2
        out[:, 1, 1] = np.exp(-p[:, 1] / eps) / eps ** 2
        return out

    return Analytic("exp_layer", f"exp(-x/{eps:g}) + exp(-y/{eps:g})",
                    lambda p: np.exp(-p[:, 0] / eps) + np.exp(-p[:, 1] / eps),
                    lambda p: -np.stack([np.exp(-p[:, 0] / eps), np.exp(-p[:, 1] / eps)], axis=1) / eps,
                    hess)


def _tanh_front(beta: float = 40.0) -> Analytic:
    def phi(p):
        g = np.stack([-0.5 * np.pi * np.cos(2 * np.pi * p[:, 0]), np.ones(len(p))], axis=1)
        return p[:, 1] - 0.5 - 0.25 * np.sin(2 * np.pi * p[:, 0]), g

    def grad(p):
        f, g = phi(p)
        t = np.tanh(beta * f)
        return (beta * (1 - t * t))[:, None] * g

    def hess(p):
        f, g = phi(p)
        t = np.tanh(beta * f)
        d1, d2 = beta * (1 - t * t), -2 * beta * beta * t * (1 - t * t)
        out = d2[:, None, None] * g[:, :, None] * g[:, None, :]
        out[:, 0, 0] += d1 * np.pi ** 2 * np.sin(2 * np.pi * p[:, 0])
        return out

    return Analytic("tanh_front", f"tanh({beta:g}(y-0.5-0.25 sin(2 pi x)))",
                    lambda p: np.tanh(beta * phi(p)[0]), grad, hess)


FUNCTIONS: Dict[str, Callable[[], Analytic]] = {
    "atan_front": _atan_front, "exp_layer": _exp_layer, "tanh_front": _tanh_front}


def abs_clamped(a: np.ndarray, b: np.ndarray, c: np.ndarray, scale: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Components of ``scale |H|`` with its eigenvalues clamped to sizes in ``[H_MIN, H_MAX]``,
    for the symmetric (indefinite) ``H = [[a, b], [b, c]]``, in closed form: the metric is
    evaluated at every point the mesher asks about, and a stacked ``eigh`` with an ``einsum``
    was 7-9 % of anisomesh's time on the interp cases (0.14 s of 1.9 s CPU on tanh_front).
    The eigenvalue of larger magnitude is ``m +- r`` (no cancellation), the other
    ``det / it`` (full relative precision, whatever the signs); the eigenvector directions come
    from the reflection form of :func:`anisomesh.metric.tensors.spectral_abc`."""
    m, h = 0.5 * (a + c), 0.5 * (a - c)
    r = np.hypot(h, b)
    big = np.where(m >= 0.0, m + r, m - r)           # |big| = |m| + r >= |other|
    det = a * c - b * b
    other = np.where(big != 0.0, det / np.where(big != 0.0, big, 1.0), 0.0)
    lo, hi = H_MAX ** -2, H_MIN ** -2
    f_big = np.clip(scale * np.abs(big), lo, hi)      # f(m + r) when m >= 0, else f(m - r)
    f_other = np.clip(scale * np.abs(other), lo, hi)
    pos = m >= 0.0
    f1, f2 = np.where(pos, f_big, f_other), np.where(pos, f_other, f_big)   # f(m + r), f(m - r)
    mean, half = 0.5 * (f1 + f2), 0.5 * (f1 - f2)
    split = r > 0.0
    safe = np.where(split, r, 1.0)
    cp, sp = np.where(split, h / safe, 1.0), np.where(split, b / safe, 0.0)
    return mean + half * cp, half * sp, mean - half * cp


class HessianMetric:
    """``(N,2) -> (N,2,2)``: ``c |H(x)|`` with sizes clamped to ``[H_MIN, H_MAX]``."""

    def __init__(self, fn: Analytic, scale: float):
        self.fn, self.scale = fn, float(scale)

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        H = self.fn.hessian(np.asarray(xy, dtype=float).reshape(-1, 2))
        return join(*abs_clamped(H[:, 0, 0], 0.5 * (H[:, 0, 1] + H[:, 1, 0]), H[:, 1, 1], self.scale))

    def describe(self) -> str:
        return f"interpolation metric of {self.fn.describe}, c={self.scale:.4g}"


def unit_square_count(metric: Callable, n: int = 800) -> float:
    """Expected count of ``metric`` on the unit square (midpoint rule on an n x n grid)."""
    g = (np.arange(n) + 0.5) / n
    X, Y = np.meshgrid(g, g)
    M = metric(np.stack([X.ravel(), Y.ravel()], axis=1))
    det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
    return float(np.sqrt(np.maximum(det, 0.0)).sum() / (n * n) / SQ3_4)


def hessian_metric(name: str, count: float, n: int = 800) -> HessianMetric:
    """The interpolation metric of function ``name`` whose expected count is ``count``.

    The Hessian's eigenvalues on an n x n midpoint grid are computed once; the count of
    ``c |H|`` (clamped) is then a cheap monotone function of ``c``, solved by bisection on
    ``log c`` around the unclamped estimate.
    """
    fn = FUNCTIONS[name]()
    g = (np.arange(n) + 0.5) / n
    X, Y = np.meshgrid(g, g)
    H = fn.hessian(np.stack([X.ravel(), Y.ravel()], axis=1))
    lam = np.abs(np.linalg.eigvalsh(0.5 * (H + np.transpose(H, (0, 2, 1)))))

    def grid_count(c: float) -> float:
        lc = np.clip(c * lam, H_MAX ** -2, H_MIN ** -2)
        return float(np.sqrt(lc[:, 0] * lc[:, 1]).sum() / (n * n) / SQ3_4)

    c0 = count * SQ3_4 / max(float(np.sqrt(lam[:, 0] * lam[:, 1]).mean()), 1e-300)
    lo, hi = c0 * 1e-4, c0 * 1e4
    while hi / lo > 1.0001:
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if grid_count(mid) < count else (lo, mid)
    return HessianMetric(fn, np.sqrt(lo * hi))


def _rule(n: int = 6) -> Tuple[np.ndarray, np.ndarray]:
    """Collapsed Gauss rule on the reference triangle: barycentrics (Q,3) and weights (sum 1/2)."""
    x, w = np.polynomial.legendre.leggauss(n)
    x, w = 0.5 * (x + 1), 0.5 * w
    xi = np.repeat(x, n)
    eta = np.tile(x, n) * (1 - xi)
    wt = np.repeat(w, n) * np.tile(w, n) * (1 - xi)
    return np.stack([1 - xi - eta, xi, eta], axis=1), wt


def interpolation_error(fn: Analytic, points: np.ndarray, tri: np.ndarray, chunk: int = 100_000) -> Dict[str, float]:
    """P1 interpolation errors of ``fn`` on a mesh: L2, H1 seminorm, and their per-node rates."""
    bary, wt = _rule()
    uval = fn.value(points)
    l2 = h1 = 0.0
    for s in range(0, len(tri), chunk):
        t = tri[s:s + chunk]
        P = points[t]                                           # (T,3,2)
        e1, e2 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
        det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]          # 2*signed area
        q = np.einsum("qk,tkd->tqd", bary, P).reshape(-1, 2)    # quadrature points
        ui = uval[t]
        ih = np.einsum("qk,tk->tq", bary, ui)
        err = fn.value(q).reshape(len(t), -1) - ih
        # constant gradient of the interpolant: solve [e1; e2] g = [u1-u0, u2-u0]
        du = np.stack([ui[:, 1] - ui[:, 0], ui[:, 2] - ui[:, 0]], axis=1)
        g = np.stack([e2[:, 1] * du[:, 0] - e1[:, 1] * du[:, 1],
                      -e2[:, 0] * du[:, 0] + e1[:, 0] * du[:, 1]], axis=1) / det[:, None]
        ge = fn.gradient(q).reshape(len(t), -1, 2) - g[:, None, :]
        jac = np.abs(det)[:, None]
        l2 += float(np.sum(jac * wt * err ** 2))
        h1 += float(np.sum(jac * wt * np.einsum("tqd,tqd->tq", ge, ge)))
    n = len(points)
    l2, h1 = np.sqrt(l2), np.sqrt(h1)
    return {"nodes": int(n), "L2": l2, "H1": h1, "L2xN": l2 * n, "H1xsqrtN": h1 * np.sqrt(n)}


def median_errors(reps: List[Dict[str, float]]) -> Dict[str, float]:
    """The repetitions' figures, each the median over the repetitions (BAMG's meshes differ
    from run to run: on these cases its H1 per node by up to 3%),
    with ``H1xsqrtN_range`` and ``L2xN_range`` = (min, max) over them."""
    out: Dict[str, float] = {k: float(np.median([r[k] for r in reps])) for k in reps[0]}
    out["nodes"] = int(round(out["nodes"]))
    for k in ("L2xN", "H1xsqrtN"):
        out[k + "_range"] = (float(min(r[k] for r in reps)), float(max(r[k] for r in reps)))
    return out
