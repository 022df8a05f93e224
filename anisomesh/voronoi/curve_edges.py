"""The curve-edge registry: the edges of the dual that lie on input curves, and their splits.

Every curve piece of the PRCG is held as a chain of :class:`CurveEdge` between sites at exact
curve parameters.  The registry maps an edge's site pair to it, splits it (where: on a
concentric shell near a small-angle apex, else at the curve point equidistant from both ends
in their own metrics), and knows which edges are encroached and why a split was refused.  It
owns no triangulation: site positions ``P`` and tensors ``M`` are passed in (docs/design.md
sections 2.3, 3.3, 3.7).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import (
    Dict,
    ItemsView,
    Iterable,
    KeysView,
    List,
    Optional,
    Sequence,
    Set,
    Tuple,
    ValuesView,
)

import numpy as np
from scipy.optimize import brentq

from ..geometry import ops
from .encroachment import encroached
from .predicates import bilinear, dist2

Key = Tuple[int, int]

#: interior parameters (fractions) of the seeding guard (:meth:`CurveEdgeRegistry.guard_samples`):
#: points of the curve edges no seed may come closer to than their nearer end.  Seeds are a
#: start only; refinement tests encroachment with the exact predicate of :mod:`.encroachment`
CURVE_SAMPLES = np.unique(np.concatenate([np.arange(1, 9) / 9.0, np.arange(1, 8) / 8.0]))
#: at most this many steps of the bracketed Newton iteration of
#: :meth:`CurveEdgeRegistry.equidistant_points` (a bisection step each time Newton leaves the
#: bracket: 60 of them reach the last bit of any parameter range); a handful converge
EQUIDISTANT_STEPS = 60


@dataclass
class CurveEdge:
    """A curve edge between sites ``a`` (at parameter ``ta``) and ``b`` (at ``tb > ta``) of
    piece ``piece`` of input curve ``curve``."""

    curve: int
    piece: int
    a: int
    b: int
    ta: float
    tb: float


def key(a: int, b: int) -> Key:
    """The registry key of the edge between sites a and b: the ordered pair."""
    return (a, b) if a < b else (b, a)


class CurveEdgeRegistry:
    """The curve edges of a run, by :func:`key`, with the encroached ones and split refusals.

    ``curves`` are the domain's curves; ``apexes`` the sites (PRCG vertices) of small input
    angles, around which edges are split on concentric shells.  Reads like a dict of
    :class:`CurveEdge` (``get``, ``in``, ``[]``, ``keys``, ``values``, ``items``, ``len``).
    """

    def __init__(self, curves: Sequence, apexes: Iterable[int] = ()):
        self.curves = curves
        self.apexes: Set[int] = set(apexes)
        self.edges: Dict[Key, CurveEdge] = {}
        #: edges a site encroaches, to be split
        self.encroached: Set[Key] = set()
        #: edge -> why its last split was refused (for the error when refinement is stuck)
        self.refusals: Dict[Key, str] = {}
        #: (curve, a, b, ta, tb) -> the curve point equidistant from a and b
        #: (:meth:`equidistant_points`): an edge's ends never move, so each global pass
        #: solves only the edges made since the last
        self._equidistant: Dict[Tuple[int, int, int, float, float], np.ndarray] = {}

    # ---------------------------------------------------------------- the mapping
    def get(self, k: Key) -> Optional[CurveEdge]:
        return self.edges.get(k)

    def __contains__(self, k: Key) -> bool:
        return k in self.edges

    def __getitem__(self, k: Key) -> CurveEdge:
        return self.edges[k]

    def __len__(self) -> int:
        return len(self.edges)

    def keys(self) -> KeysView:
        return self.edges.keys()

    def values(self) -> ValuesView:
        return self.edges.values()

    def items(self) -> ItemsView:
        return self.edges.items()

    # ---------------------------------------------------------------- bookkeeping
    def add(self, e: CurveEdge) -> None:
        """Register e (its key replaces any edge between the same sites)."""
        self.edges[key(e.a, e.b)] = e

    def split(self, k: Key, s: int, t: float) -> Tuple[CurveEdge, CurveEdge]:
        """Replace edge ``k`` by its halves at site ``s`` = curve(t); it is no longer encroached."""
        e = self.edges.pop(k)
        self.encroached.discard(k)
        halves = (CurveEdge(e.curve, e.piece, e.a, s, e.ta, t), CurveEdge(e.curve, e.piece, s, e.b, t, e.tb))
        for h in halves:
            self.add(h)
        return halves

    def refused(self, k: Key, why: str) -> None:
        """Record why splitting ``k`` was refused."""
        self.refusals[k] = why

    def prune_encroached(self) -> None:
        """Forget encroached keys that are no longer edges."""
        self.encroached = {k for k in self.encroached if k in self.edges}

    # ---------------------------------------------------------------- encroachment
    def encroaches(self, e: CurveEdge, q: np.ndarray, Mq: np.ndarray, P: np.ndarray, M: np.ndarray) -> bool:
        """Would a site at q (tensor Mq) own part of the curve piece of e?  The one predicate
        of :mod:`.encroachment` (exact on segments and arcs), for a site of the triangulation
        and a point about to be inserted alike."""
        return bool(self.encroached_by([e], q[None], Mq[None], P, M)[0])

    def encroached_by(self, edges: Sequence[CurveEdge], q: np.ndarray, Mq: np.ndarray, P: np.ndarray,
                      M: np.ndarray) -> np.ndarray:
        """(k,) bool: does the site at ``q[k]`` (tensor ``Mq[k]``) encroach ``edges[k]``?
        :func:`.encroachment.encroached`, vectorised curve by curve; ``P``, ``M`` are the
        positions and tensors of all sites."""
        ends = np.asarray([(e.a, e.b) for e in edges], dtype=np.int64).reshape(-1, 2)
        curve_of = np.asarray([e.curve for e in edges], dtype=np.int64)
        t = np.asarray([(e.ta, e.tb) for e in edges], dtype=float).reshape(-1, 2)
        return self.encroached_by_arrays(curve_of, ends, t, q, Mq, P, M)

    def encroached_by_arrays(self, curve_of: np.ndarray, ends: np.ndarray, t: np.ndarray, q: np.ndarray,
                             Mq: np.ndarray, P: np.ndarray, M: np.ndarray) -> np.ndarray:
        """:meth:`encroached_by` for edges given as arrays: curves (k,), end sites (k, 2) and
        parameters (k, 2) (a caller holding them for many pairs need not list edge objects)."""
        out = np.zeros(len(curve_of), dtype=bool)
        for c in np.unique(curve_of):
            k = np.flatnonzero(curve_of == c)
            a, b = ends[k, 0], ends[k, 1]
            out[k] = encroached(self.curves[int(c)], t[k, 0], t[k, 1], P[a], M[a], P[b], M[b], q[k], Mq[k])
        return out

    # ---------------------------------------------------------------- seeding guard
    def guard_samples(self, edges: Sequence[CurveEdge], P: np.ndarray, M: np.ndarray
                      ) -> Tuple[np.ndarray, np.ndarray]:
        """The ``CURVE_SAMPLES`` points of many edges, stacked curve by curve (vectorised per
        curve), with the squared metric distance of each to the nearer end of its edge, in
        that end's metric: a seed closer than that encroaches the edge."""
        by_curve: Dict[int, List[CurveEdge]] = {}
        for e in edges:
            by_curve.setdefault(e.curve, []).append(e)
        z, own = [np.zeros((0, 2))], [np.zeros(0)]
        for c, mine in sorted(by_curve.items()):
            ta = np.array([e.ta for e in mine])[:, None]
            tb = np.array([e.tb for e in mine])[:, None]
            zc = np.asarray(self.curves[c].point((ta + (tb - ta) * CURVE_SAMPLES).ravel()),
                            dtype=float).reshape(-1, 2)
            a = np.repeat([e.a for e in mine], len(CURVE_SAMPLES))
            b = np.repeat([e.b for e in mine], len(CURVE_SAMPLES))
            z.append(zc)
            own.append(np.minimum(dist2(zc, P[a], M[a]), dist2(zc, P[b], M[b])))
        return np.vstack(z), np.concatenate(own)

    # ---------------------------------------------------------------- split points
    def split_point(self, e: CurveEdge, P: np.ndarray, M: np.ndarray) -> Tuple[float, np.ndarray]:
        """Where to split e: ``(t, curve(t))`` on a concentric shell near a small-angle apex,
        else at the curve point equidistant (each in its own metric) from both ends."""
        t = self.shell_parameter(e, P, M)
        if t is None:
            return self.equidistant_point(e, P, M)
        return t, np.asarray(self.curves[e.curve].point(t), dtype=float)

    def equidistant_point(self, e: CurveEdge, P: np.ndarray, M: np.ndarray) -> Tuple[float, np.ndarray]:
        """``(t, curve(t))`` equidistant from the ends of e, each in its own metric (the
        midpoint parameter when the root falls outside the edge)."""
        curve = self.curves[e.curve]
        t = float(ops.equidistant_parameter(curve, e.ta, e.tb, P[e.a], M[e.a], P[e.b], M[e.b]))
        if not (e.ta < t < e.tb):
            t = 0.5 * (e.ta + e.tb)
        return t, np.asarray(curve.point(t), dtype=float)

    def shell_parameter(self, e: CurveEdge, P: np.ndarray, M: np.ndarray) -> Optional[float]:
        """Split parameter on a concentric shell around a small-angle apex end of e, or None.

        Shell radii are powers of two in the apex metric, clamped to the middle third of the
        edge, so the two curves of a small angle are split at equal distances from the apex
        and the triangles between them stay good.
        """
        if e.a in self.apexes:
            apex, other = e.a, e.b
        elif e.b in self.apexes:
            apex, other = e.b, e.a
        else:
            return None
        p0, M0 = P[apex], M[apex]
        L = math.sqrt(float(dist2(P[other], p0, M0)))
        r = 2.0 ** round(math.log2(L / 2.0))
        r = min(max(r, L / 3.0), 2.0 * L / 3.0)
        curve = self.curves[e.curve]

        def g(t: float) -> float:
            return math.sqrt(float(dist2(np.asarray(curve.point(t), dtype=float), p0, M0))) - r

        ga, gb = g(e.ta), g(e.tb)
        if ga * gb >= 0:
            return None
        return float(brentq(g, e.ta, e.tb, xtol=1e-14 * max(1.0, abs(e.tb - e.ta)), rtol=1e-15))

    def equidistant_points(self, edges: Sequence[CurveEdge], P: np.ndarray, M: np.ndarray) -> np.ndarray:
        """For many edges at once, the curve point equidistant from both ends (each in its own
        metric): a vectorised root search on the parameter, curve by curve (where the Voronoi
        arc of a boundary edge meets the curve).  Each edge is solved once per run: the sites
        ``P``, ``M`` of an edge's ends are fixed once it is registered."""
        out = np.zeros((len(edges), 2))
        names = [(e.curve, e.a, e.b, e.ta, e.tb) for e in edges]
        todo = [i for i, n in enumerate(names) if n not in self._equidistant]
        if todo:
            found = self._solve_equidistant([edges[i] for i in todo], P, M)
            for i, z in zip(todo, found):
                self._equidistant[names[i]] = z
        for i, n in enumerate(names):
            out[i] = self._equidistant[n]
        return out

    def _solve_equidistant(self, edges: Sequence[CurveEdge], P: np.ndarray, M: np.ndarray) -> np.ndarray:
        """The root search of :meth:`equidistant_points` for ``edges``, curve by curve."""
        out = np.zeros((len(edges), 2))
        if not edges:
            return out
        cid = np.asarray([e.curve for e in edges])
        A = np.asarray([e.a for e in edges])
        B = np.asarray([e.b for e in edges])
        lo0 = np.asarray([e.ta for e in edges], dtype=float)
        hi0 = np.asarray([e.tb for e in edges], dtype=float)
        for c in np.unique(cid):
            sel = np.flatnonzero(cid == c)
            a, b = A[sel], B[sel]
            out[sel] = equidistant_newton(self.curves[int(c)], lo0[sel], hi0[sel], P[a], M[a], P[b], M[b])
        return out


def sides_on(T: np.ndarray, live: np.ndarray, keys: Sequence[Key]) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sides of the live triangles ``T[live]`` that are edges ``keys``: ``(triangle ids,
    side index i (the side opposite vertex i), which keys have a side)``, by one integer key
    per side (searching each edge's star one by one was a tenth of curve recovery)."""
    found = np.zeros(len(keys), dtype=bool)
    if not len(keys) or not len(live):
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), found
    K = np.asarray(keys, dtype=np.int64).reshape(-1, 2)
    n = int(max(int(K.max()), int(T[live].max()))) + 1
    want = K[:, 0] * n + K[:, 1]
    order = np.argsort(want, kind="stable")
    ts, sides = [], []
    for i in range(3):
        a, b = T[live, (i + 1) % 3], T[live, (i + 2) % 3]
        side = np.minimum(a, b) * n + np.maximum(a, b)
        j = np.clip(np.searchsorted(want, side, sorter=order), 0, len(want) - 1)
        hit = want[order[j]] == side
        found[order[j[hit]]] = True
        ts.append(live[hit])
        sides.append(np.full(int(hit.sum()), i, dtype=np.int64))
    return np.concatenate(ts), np.concatenate(sides), found


def equidistant_newton(curve, ta: np.ndarray, tb: np.ndarray, pa: np.ndarray, Ma: np.ndarray,
                       pb: np.ndarray, Mb: np.ndarray) -> np.ndarray:
    """Points ``curve(t)``, ``t`` in ``[ta, tb]``, with ``d_a = d_b`` (each end in its own metric).

    ``f(t) = d_a(c(t))^2 - d_b(c(t))^2`` is negative at ``ta`` (the curve point is site a)
    and positive at ``tb``.  Newton steps on f, each kept inside the bracket that the signs
    of f shrink (a bisection step when Newton leaves it or f does not increase), from the
    middle of the edge; an element stops once its step rounds to nothing.  A fixed count of
    60 bisections cost 15% of a run on the bench's lines-and-curves case; this takes 2-9
    rounds there.  Every element's steps depend on that element alone, so a point does not depend on
    the batch it is solved in.
    """
    lo, hi = ta.astype(float).copy(), tb.astype(float).copy()
    t = 0.5 * (lo + hi)
    tol = 4.0 * np.finfo(float).eps * np.maximum(np.abs(lo), np.abs(hi))
    live = np.arange(len(t))
    for _ in range(EQUIDISTANT_STEPS):
        if not len(live):
            break
        tl = t[live]
        z = np.asarray(curve.point(tl), dtype=float).reshape(-1, 2)
        dz = np.asarray(curve.derivative(tl), dtype=float).reshape(-1, 2)
        ua, ub = z - pa[live], z - pb[live]
        g = bilinear(ua, Ma[live], ua) - bilinear(ub, Mb[live], ub)
        dg = 2.0 * (bilinear(ua, Ma[live], dz) - bilinear(ub, Mb[live], dz))
        lo[live] = np.where(g < 0, tl, lo[live])
        hi[live] = np.where(g > 0, tl, hi[live])
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = tl - g / dg
        lo_l, hi_l, eps = lo[live], hi[live], tol[live]
        # converged: the step rounds to nothing, or the bracket has no room left
        done = (g == 0) | ((dg > 0) & (np.abs(newton - tl) <= eps)) | (hi_l - lo_l <= eps)
        # a Newton step onto a bracket end is not taken: the rounding steps of f (the curve
        # point moves by whole ulps of its coordinates) made it hop between two ends
        inside = (dg > 0) & (newton > lo_l) & (newton < hi_l)
        t[live] = np.where(done, np.where(g == 0, tl, newton), np.where(inside, newton, 0.5 * (lo_l + hi_l)))
        live = live[~done]
    return np.asarray(curve.point(t), dtype=float).reshape(-1, 2)
