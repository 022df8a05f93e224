"""Crossings, overlaps, T-junctions and self-intersections of curves, found on the exact curves.

Candidates come from the polylines: pairs of segments closer than their chord errors plus the
tolerance (axis-aligned boxes first, then exact segment-segment distances, vectorised).
Neighbouring candidate pairs are grouped, and each group is settled on the exact curves by a
bounded least-squares solve of ``c_i(s) = c_j(t)``.  A group whose curves come within ``tol``
of each other away from a shared end point raises :class:`IntersectionError`.  A group whose
polylines touch although the curves do not is refined (segments bisected) and checked again,
so that the polylines handed to shapely are free of crossings too.
"""
from __future__ import annotations

from typing import Dict, List, Sequence, Tuple

import numpy as np
from scipy.optimize import least_squares

from ..errors import GeometryError, IntersectionError
from . import polyline as pl
from .ops import describe

MAX_ROUNDS = 12


def _orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    return (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Distance from points ``p`` to segments ``ab`` and the fraction of the foot along ``ab``."""
    d = b - a
    dd = np.einsum("ij,ij->i", d, d)
    u = np.clip(np.einsum("ij,ij->i", p - a, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    return np.hypot(*(a + u[:, None] * d - p).T), u


def segment_distance(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray):
    """Distances between segments ``a0a1`` and ``b0b1`` (m, 2 each), and fractions (u, v) of the
    closest points along each."""
    o1, o2 = _orient(b0, b1, a0), _orient(b0, b1, a1)
    o3, o4 = _orient(a0, a1, b0), _orient(a0, a1, b1)
    cross = (o1 * o2 < 0) & (o3 * o4 < 0)
    d_a0, v_a0 = _point_segment(a0, b0, b1)
    d_a1, v_a1 = _point_segment(a1, b0, b1)
    d_b0, u_b0 = _point_segment(b0, a0, a1)
    d_b1, u_b1 = _point_segment(b1, a0, a1)
    dist = np.stack([d_a0, d_a1, d_b0, d_b1])
    u = np.stack([np.zeros_like(v_a0), np.ones_like(v_a1), u_b0, u_b1])
    v = np.stack([v_a0, v_a1, np.zeros_like(u_b0), np.ones_like(u_b1)])
    k = np.argmin(dist, axis=0)
    idx = np.arange(len(k))
    best, bu, bv = dist[k, idx], u[k, idx], v[k, idx]
    with np.errstate(divide="ignore", invalid="ignore"):
        cu = np.where(cross, o1 / (o1 - o2), bu)
        cv = np.where(cross, o3 / (o3 - o4), bv)
    return np.where(cross, 0.0, best), cu, cv


def _groups(a: np.ndarray, b: np.ndarray) -> List[np.ndarray]:
    """Group candidate index pairs that are neighbours (|da| <= 1 and |db| <= 1)."""
    parent = list(range(len(a)))

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    where: Dict[Tuple[int, int], int] = {(int(x), int(y)): k for k, (x, y) in enumerate(zip(a, b))}
    for k, (x, y) in enumerate(zip(a, b)):
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                j = where.get((int(x) + dx, int(y) + dy))
                if j is not None:
                    ra, rb = find(k), find(j)
                    if ra != rb:
                        parent[max(ra, rb)] = min(ra, rb)
    roots = np.array([find(k) for k in range(len(a))])
    return [np.nonzero(roots == r)[0] for r in np.unique(roots)]


def _name(curves: Sequence, i: int) -> str:
    return f"curve {i} ({describe(curves[i])})"


def _fmt(p) -> str:
    return f"({p[0]:.9g}, {p[1]:.9g})"


def _closest(ci, cj, s0: float, t0: float, sb: Tuple[float, float], tb: Tuple[float, float]):
    """Local minimum of ``|c_i(s) - c_j(t)|`` over the box ``sb x tb`` from ``(s0, t0)``."""
    lo = np.array([sb[0], tb[0]])
    hi = np.array([sb[1], tb[1]])
    x0 = np.clip([s0, t0], lo + 1e-12 * (hi - lo), hi - 1e-12 * (hi - lo))

    def res(x):
        return np.asarray(ci.point(x[0]), dtype=float) - np.asarray(cj.point(x[1]), dtype=float)

    def jac(x):
        return np.column_stack([np.asarray(ci.derivative(x[0]), dtype=float),
                                -np.asarray(cj.derivative(x[1]), dtype=float)])

    sol = least_squares(res, x0, jac=jac, bounds=(lo, hi), method="trf",
                        xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=200)
    return float(sol.x[0]), float(sol.x[1]), float(np.hypot(*res(sol.x)))


def _box_pairs(pa: pl.Polyline, pb: pl.Polyline, ea: np.ndarray, eb: np.ndarray):
    """Index pairs of segments of ``pa`` and ``pb`` whose inflated boxes overlap."""
    lo_a = np.minimum(pa.xy[:-1], pa.xy[1:]) - ea[:, None]
    hi_a = np.maximum(pa.xy[:-1], pa.xy[1:]) + ea[:, None]
    lo_b = np.minimum(pb.xy[:-1], pb.xy[1:]) - eb[:, None]
    hi_b = np.maximum(pb.xy[:-1], pb.xy[1:]) + eb[:, None]
    # keep only segments inside the other polyline's overall box
    ka = np.nonzero(np.all((hi_a >= lo_b.min(axis=0)) & (lo_a <= hi_b.max(axis=0)), axis=1))[0]
    kb = np.nonzero(np.all((hi_b >= lo_a.min(axis=0)) & (lo_b <= hi_a.max(axis=0)), axis=1))[0]
    out_a, out_b = [], []
    for start in range(0, len(ka), 256):
        sa = ka[start:start + 256]
        m = np.all((hi_a[sa, None, :] >= lo_b[None, kb, :]) & (lo_a[sa, None, :] <= hi_b[None, kb, :]),
                   axis=2)
        ia, ib = np.nonzero(m)
        out_a.append(sa[ia])
        out_b.append(kb[ib])
    if not out_a:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    return np.concatenate(out_a), np.concatenate(out_b)


def check(curves: Sequence, polys: List[pl.Polyline], ends: np.ndarray, vertices: np.ndarray,
          tol: float, size: float) -> List[pl.Polyline]:
    """Raise IntersectionError where curves meet away from shared end points.

    ``ends[i] = (start vertex id, end vertex id)`` of curve ``i``; ``vertices`` their
    coordinates.  Returns the polylines, refined where needed so that no two of them touch
    except at shared end points.
    """
    polys = list(polys)
    for _ in range(MAX_ROUNDS):
        infl = [2.0 * p.sag + tol for p in polys]
        lo = np.array([p.xy.min(axis=0) - e.max() for p, e in zip(polys, infl)])
        hi = np.array([p.xy.max(axis=0) + e.max() for p, e in zip(polys, infl)])
        refine: Dict[int, List[np.ndarray]] = {}
        unresolved = None
        near = np.all((hi[:, None, :] >= lo[None, :, :]) & (lo[:, None, :] <= hi[None, :, :]), axis=2)
        for i, j in zip(*np.nonzero(np.triu(near))):
            i, j = int(i), int(j)
            for seg_i, seg_j, gap in _pair(curves, polys, ends, vertices, infl, i, j, tol, size):
                refine.setdefault(i, []).append(seg_i)
                refine.setdefault(j, []).append(seg_j)
                unresolved = (i, j, gap)
        if not refine:
            return polys
        for k, segs in refine.items():
            polys[k] = pl.refine(curves[k], polys[k], np.concatenate(segs))
    i, j, gap = unresolved
    raise GeometryError(f"{_name(curves, i)} and {_name(curves, j)} come within {gap:.3g} of each "
                        "other without meeting: too close to separate reliably", curve=i)


def _pair(curves, polys, ends, vertices, infl, i: int, j: int, tol: float, size: float):
    """Check curves ``i`` and ``j`` (``i == j``: self-intersection); returns groups to refine."""
    touch = 1e-12 * size
    pa, pb = polys[i], polys[j]
    if i == j:  # a closed curve meets itself at its joint
        shared = {int(ends[i, 0])} if ends[i, 0] == ends[i, 1] else set()
    else:
        shared = set(ends[i].tolist()) & set(ends[j].tolist())
    a, b = _box_pairs(pa, pb, infl[i], infl[j])
    if i == j:
        keep = b >= a + 2
        if ends[i, 0] == ends[i, 1]:
            keep &= ~((a == 0) & (b == pa.n - 1))
        a, b = a[keep], b[keep]
    else:
        for v in shared:
            adj_a = [k for k, e in ((0, ends[i, 0]), (pa.n - 1, ends[i, 1])) if e == v]
            adj_b = [k for k, e in ((0, ends[j, 0]), (pb.n - 1, ends[j, 1])) if e == v]
            keep = ~(np.isin(a, adj_a) & np.isin(b, adj_b))
            a, b = a[keep], b[keep]
    if not len(a):
        return []
    d, u, w = segment_distance(pa.xy[a], pa.xy[a + 1], pb.xy[b], pb.xy[b + 1])
    close = d <= infl[i][a] + infl[j][b]
    a, b, d, u, w = a[close], b[close], d[close], u[close], w[close]
    out = []
    for g in _groups(a, b):
        k = _start(g, d, pa.xy[a] + u[:, None] * (pa.xy[a + 1] - pa.xy[a]), vertices, shared, tol)
        s0 = pa.t[a[k]] + u[k] * (pa.t[a[k] + 1] - pa.t[a[k]])
        t0 = pb.t[b[k]] + w[k] * (pb.t[b[k] + 1] - pb.t[b[k]])
        grow = 0 if i == j else 1
        sa = (pa.t[max(a[g].min() - grow, 0)], pa.t[min(a[g].max() + 1 + grow, pa.n)])
        sb = (pb.t[max(b[g].min() - grow, 0)], pb.t[min(b[g].max() + 1 + grow, pb.n)])
        s, t, gap = _closest(curves[i], curves[j], s0, t0, sa, sb)
        if gap <= tol:
            p = np.asarray(curves[i].point(s), dtype=float)
            q = np.asarray(curves[j].point(t), dtype=float)
            near = [v for v in shared
                    if max(np.hypot(*(p - vertices[v])), np.hypot(*(q - vertices[v])))
                    <= _joint_radius(curves[i], curves[j], ends[i], ends[j], v, tol, size)]
            if near:
                continue
            _raise(curves, i, j, s, t, p)
        if d[g].min() <= touch:
            out.append((a[g], b[g], gap))
    return out


def _outward(curve, at_start: bool) -> np.ndarray:
    t = curve.t0 if at_start else curve.t1
    d = np.asarray(curve.derivative(t), dtype=float)
    return d if at_start else -d


def _joint_radius(ci, cj, ends_i, ends_j, v: int, tol: float, size: float) -> float:
    """How far from their shared vertex ``v`` two curves may stay within ``tol`` of each other.

    Curves leaving ``v`` at an angle ``a`` part linearly and are closer than ``tol`` up to about
    ``tol / a`` from it; tangent curves (a cusp, ``a = 0``) part quadratically, up to about
    ``sqrt(tol size)``.  Closeness within this radius is the joint itself, not an intersection.
    """
    angles = []
    for si in [k for k in (0, 1) if ends_i[k] == v]:
        for sj in [k for k in (0, 1) if ends_j[k] == v and not (ci is cj and k == si)]:
            a, b = _outward(ci, si == 0), _outward(cj, sj == 0)
            cosang = np.dot(a, b) / max(np.hypot(*a) * np.hypot(*b), 1e-300)
            angles.append(float(np.arccos(np.clip(cosang, -1.0, 1.0))))
    ang = min(angles)
    return 100 * tol + min(10 * tol / max(ang, 1e-300), 10 * np.sqrt(tol * size))


def _start(g: np.ndarray, d: np.ndarray, xy: np.ndarray, vertices: np.ndarray, shared, tol: float) -> int:
    """Candidate pair to start from: the closest one, preferring pairs away from shared vertices
    (so that an overlap running into a shared vertex is not mistaken for the legal joint)."""
    if shared:
        far = np.ones(len(g), dtype=bool)
        for v in shared:
            far &= np.hypot(*(xy[g] - vertices[v]).T) > 1000 * tol
        if np.any(far):
            g = g[far]
    return int(g[np.argmin(d[g])])


def _raise(curves, i: int, j: int, s: float, t: float, p: np.ndarray):
    if i == j:
        raise IntersectionError(f"{_name(curves, i)} intersects itself at {_fmt(p)} "
                                f"(parameters {s:.9g} and {t:.9g})", [i, i], p)
    ci, cj = curves[i], curves[j]
    span_i, span_j = ci.t1 - ci.t0, cj.t1 - cj.t0
    at_end_i = min(abs(s - ci.t0), abs(s - ci.t1)) <= 1e-9 * span_i
    at_end_j = min(abs(t - cj.t0), abs(t - cj.t1)) <= 1e-9 * span_j
    if at_end_i != at_end_j:
        end, other = (i, j) if at_end_i else (j, i)
        raise IntersectionError(
            f"an end point of {_name(curves, end)} lies on the interior of {_name(curves, other)} "
            f"at {_fmt(p)} (a T-junction): split curve {other} there so the curves share an end "
            "point", [i, j], p)
    di = np.asarray(ci.derivative(s), dtype=float)
    dj = np.asarray(cj.derivative(t), dtype=float)
    sin = abs(di[0] * dj[1] - di[1] * dj[0]) / max(np.hypot(*di) * np.hypot(*dj), 1e-300)
    if sin < 1e-3:
        raise IntersectionError(f"{_name(curves, i)} and {_name(curves, j)} overlap or touch "
                                f"(nearly tangent) at {_fmt(p)}", [i, j], p)
    raise IntersectionError(f"{_name(curves, i)} and {_name(curves, j)} cross at {_fmt(p)}",
                            [i, j], p)
