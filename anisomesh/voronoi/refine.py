"""Voronoi refinement on a PRCG (seed paper steps 1-2; docs/design.md sections 2, 3.7).

The driver keeps a :class:`DualTriangulation` whose curve edges are flagged, evaluates every
new triangle once (Voronoi vertex, local nearest-site test, wedge, quality, size, curve
encroachment by the opposite site), flips locally non-dual edges, and inserts violators in
rounds.  A violator whose cell would reach a curve is not inserted; that curve edge is split
on the exact curve instead.  When no local violator remains, sound global checks (k-d trees
over all sites, radii from metric eigenvalue bounds) look for anything local tests missed.

What is bad is :mod:`.criteria`; the curve edges and their splits are :mod:`.curve_edges`;
the sites before refinement are :mod:`.initial`; regions are :mod:`.regions`.  Every insertion
attempt ends in an :class:`Outcome`.
"""
from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Sequence, Set, Tuple

import numpy as np

from ..defaults import MAX_SITES, MIN_ANGLE, SIZE_BOUND
from ..errors import Cancelled, RefinementError, SiteBudgetError
from . import criteria, global_checks, initial, regions
from .conic import voronoi_vertices_all_roots_batch
from .corners import small_input_angles
from .criteria import NONLOCAL, WEDGE
from .curve_edges import CurveEdge, CurveEdgeRegistry, Key, key, sides_on
from .flips import flip_rounds
from .predicates import dist2, voronoi_vertices_newton
from .search import SiteIndex
from .seeding import interior_sites
from .triangulation import Blocked, Deferred, DualTriangulation, Refused

#: within a round of insertions, progress is reported (and cancellation honoured) after
#: every this many violators
REPORT_EVERY = 256
#: a curve edge shorter than this (metric units, in both end metrics) is not split for a
#: violator whose Voronoi vertex lies beyond it: its centroid is inserted instead.  Where a
#: strongly anisotropic front meets a boundary obliquely, such vertices lie outside again
#: and again and the splits cascaded (the bench's tanh front at 1500 triangles: curve edges
#: down to 0.008 metric units without the bound, 0.49 with it; at 6000, 8% fewer nodes)
BLOCKED_SPLIT_MIN = 0.7
#: a NONLOCAL violator's point is not a vertex of the diagram (a site is nearer to it than
#: its own three), and it can lie right next to that site: it is refused (and the triangle's
#: centroid tried, as for any refused point) when it is closer than this (metric units, in
#: either metric) to a site of its cavity.  Campaign seed 89 (a 4,937:1 layer): two such
#: points 0.00017 units apart started a cascade of ever smaller triangles along the layer
#: that ended in triangles of area 4e-14; with the floor, no degenerate triangle.  Poor and
#: size violators are Voronoi vertices, as far from every site as from their own three
NONLOCAL_SEPARATION = 0.05


class Phase(enum.Enum):
    """Where a run is: :meth:`Refiner.run` calls :meth:`Refiner.seed`,
    :meth:`Refiner.recover_curves` and :meth:`Refiner.refine` once each, in this order."""

    NEW = enum.auto()
    SEEDED = enum.auto()        # sites, frame, initial dual, registered curve edges
    RECOVERED = enum.auto()     # every curve edge in the dual and flagged; outside dropped
    REFINED = enum.auto()       # no violator left


class Outcome(enum.Enum):
    """What one attempt to insert a point (a violator's, or a curve split's) did."""

    #: a site went in (or the curve edge the point encroaches, or lies behind, was split)
    DONE = enum.auto()
    #: its cavity reached a triangle made this round (no Voronoi vertex yet): next round
    DEFERRED = enum.auto()
    #: the point lies behind a curve edge whose split was not done
    FAILED_SPLIT = enum.auto()
    #: the point lies behind a curve edge too short to split (``BLOCKED_SPLIT_MIN``)
    SPARED = enum.auto()
    #: the point cannot go in (cavity not valid, too close to a site, edge not splittable)
    REFUSED = enum.auto()


#: outcomes after which a violator tries another point (its centroid)
RETRY = (Outcome.SPARED, Outcome.REFUSED)


@dataclass
class RefineOptions:
    min_angle: float = MIN_ANGLE       # degrees, measured by each vertex's metric
    size_bound: float = SIZE_BOUND     # max Voronoi radius r_t, in metric units
    curve_length: float = 1.0          # target metric length of curve edges at seeding
    seed_interior: bool = True         # pack interior sites before refining
    max_sites: int = MAX_SITES
    max_rounds: int = 100_000
    flip_rounds: int = 30
    seed_cycles: int = 7               # cycles of metric-unit optimisation of the seeds
    seed_settle: int = 3               # then relocation-only cycles (no splits or collapses)
    progress: Optional[Callable[[float, str], Optional[bool]]] = None
    expected: float = 0.0              # expected triangle count (for progress only)


@dataclass
class RefineResult:
    tri: DualTriangulation
    edges: Dict[Key, CurveEdge]
    site_curve: np.ndarray
    site_param: np.ndarray
    triangles: np.ndarray
    regions: np.ndarray
    exempt: np.ndarray
    stats: Dict[str, float] = field(default_factory=dict)


class Refiner:
    """One meshing run: :meth:`run` (:meth:`seed`, :meth:`recover_curves`, :meth:`refine`),
    then :meth:`result` (also of a run stopped by an error, once seeded).

    It keeps the dual (``tri``, with the per-triangle criteria), the curve-edge registry
    (``edges``), each site's curve and parameter, and the violator loop's bookkeeping.
    """

    def __init__(self, domain, metric, options: RefineOptions):
        self.domain = domain
        self.metric = metric
        self.opt = options
        self.phase = Phase.NEW
        #: the dual; made by :meth:`seed`
        self.tri: Optional[DualTriangulation] = None
        self.theta = math.radians(options.min_angle)
        self.site_curve: List[int] = []
        self.site_param: List[float] = []
        self.refused: Set[int] = set()
        self.wedge_points: Dict[int, np.ndarray] = {}
        #: what the last global pass cleared (the next tests it against new sites only)
        self.cleared = global_checks.Cleared()
        self.blocked_once: Set[int] = set()
        #: seconds of the phases of :meth:`run`
        self.timings: Dict[str, float] = {}
        self.stats: Dict[str, float] = {"inserted": 0, "curve_splits": 0, "flips": 0, "refused": 0,
                                        "deferred": 0, "global_passes": 0, "fallback_vertices": 0,
                                        "rounds": 0, "spared_splits": 0}
        # concentric shells also where the angle facing away from the domain is small; the
        # exemptions are the angles inside the domain (region >= 0), found in the same pass
        small = small_input_angles(domain, metric, outside=True)
        self.small_angles = [a for a in small if a.region >= 0]
        self.edges = CurveEdgeRegistry(domain.curves, (a.vertex for a in small))

    # ----------------------------------------------------------------- helpers
    def _enter(self, before: Phase, after: Phase) -> None:
        """Start the phase that follows ``before``: the phases run once each, in order."""
        if self.phase is not before:
            raise RuntimeError(f"the refiner's {after.name.lower()} phase needs phase {before.name}, "
                               f"not {self.phase.name}")
        self.phase = after

    def _metric(self, xy: np.ndarray) -> np.ndarray:
        return np.asarray(self.metric(np.atleast_2d(xy)), dtype=float)

    def _report(self, message: str) -> None:
        cb = self.opt.progress
        if cb is None:
            return
        tri = self.tri
        frac = 0.0
        if self.opt.expected > 0:
            frac = min(0.99, float(np.count_nonzero(tri.alive[: tri.m])) / (1.15 * self.opt.expected))
        if cb(frac, message) is False:
            raise Cancelled("meshing cancelled by the caller", mesh=None)

    # ----------------------------------------------------------------- the run
    def run(self, notify: Callable[[float, str], None]) -> None:
        """The whole run, the engine's one entry point: :meth:`seed`, :meth:`recover_curves`
        and :meth:`refine`, in that order, with ``notify(fraction, message)`` before each
        phase and the phases' seconds in ``timings`` (``initial_s``, ``refine_s``); then
        :meth:`result` gives the mesh (also of a run stopped by an error, once seeded)."""
        t1 = time.perf_counter()
        notify(0.0, f"seeding (about {self.opt.expected:.0f} triangles expected)")
        self.seed()
        notify(0.05, f"initial triangulation of {self.tri.n} sites")
        self.recover_curves()
        self.timings["initial_s"] = time.perf_counter() - t1
        notify(0.1, "refining")
        t2 = time.perf_counter()
        self.refine()
        self.timings["refine_s"] = time.perf_counter() - t2

    # ----------------------------------------------------------------- initial phase
    def seed(self) -> None:
        """Seed steps 0-1 of docs/design.md section 3: curve sites about ``curve_length``
        metric units apart at exact parameters, interior sites (when ``seed_interior``), the
        frame, the initial Delaunay triangulation, the seed optimisation; registers the curve
        edges.  No seed encroaches a curve edge (the guard samples of the pending edges)."""
        self._enter(Phase.NEW, Phase.SEEDED)
        d, opt = self.domain, self.opt
        P, self.site_curve, self.site_param, pending = initial.curve_sites(d, self.metric, opt.curve_length)
        n_fixed = len(P)
        M = self._metric(P)
        # no seed may encroach a curve edge: clearance from the curve sites alone let a
        # lattice point into the sliver between a circle and the polygon that samples it
        # (1e-6 inside a hole, halfway between two curve sites), where no split could clear it
        guard = self.edges.guard_samples(pending, P, M) if opt.seed_interior else None
        if opt.seed_interior:
            X, MX = interior_sites(d, self.metric, P, M, guard=guard, with_tensors=True)
            if len(X):
                P = np.vstack([P, X])
                M = np.vstack([M, MX])
                self._add_free_sites(len(X))
        self.stats["seeded_sites"] = len(P)
        frame, Mframe = initial.frame_sites(d.bbox, M)
        P, M = np.vstack([P, frame]), np.vstack([M, Mframe])
        self._add_free_sites(len(frame))
        self.tri = initial.initial_triangulation(P, M)
        if opt.seed_interior and (opt.seed_cycles > 0 or opt.seed_settle > 0):
            self.tri, seeds, seed_stats = initial.optimise_seeds(
                self.tri, d, self._metric, n_fixed, len(frame), guard, opt.flip_rounds, opt.seed_cycles,
                opt.seed_settle)
            del self.site_curve[n_fixed:], self.site_param[n_fixed:]
            self._add_free_sites(self.tri.n - n_fixed)
            self.stats["seeded_sites"] = n_fixed + seeds
            for k, v in seed_stats.items():
                self.stats["seed_" + k] = v
        for e in pending:
            self.edges.add(e)

    def _add_free_sites(self, count: int) -> None:
        """Record ``count`` new sites on no curve."""
        self.site_curve += [-1] * count
        self.site_param += [float("nan")] * count

    # ----------------------------------------------------------------- evaluation
    def evaluate_pending(self) -> np.ndarray:
        """Voronoi vertex and violation flags of every triangle made since the last call;
        returns the ids evaluated."""
        tri = self.tri
        ids = np.asarray(tri.pending, dtype=np.int64)
        ids = ids[tri.alive[ids]]
        tri.pending = []
        if not len(ids):
            return ids
        self.stats["evaluated"] = self.stats.get("evaluated", 0) + len(ids)
        T = tri.T[ids]
        Pt, Mt = tri.P[T], tri.M[T]
        q, r2, ok = voronoi_vertices_newton(Pt, Mt)
        # opposite sites across each edge (local nearest-site test)
        nb = tri.N[ids]
        opp = np.full((len(ids), 3), -1, dtype=np.int64)
        for i in range(3):
            has = nb[:, i] >= 0
            u = nb[has, i]
            a, b = T[has, (i + 1) % 3], T[has, (i + 2) % 3]
            opp[has, i] = tri.T[u].sum(axis=1) - a - b
        if not ok.all():
            self._fallback_vertices(np.flatnonzero(~ok), Pt, Mt, opp, q, r2, ok)
        tri.V[ids] = q
        tri.R2[ids] = r2
        tri.vstate[ids] = np.where(ok, 1, 2)
        nonlocal_ = criteria.nonlocal_edges(q, r2, ok, opp, tri.P, tri.M)
        poor, exempt = criteria.quality(T, Pt, Mt, self.theta, self.small_angles, lambda: self._node_curves(T))
        flags = criteria.flags(ok, nonlocal_, criteria.wedged(q, Pt, Mt), poor, exempt, r2, self.opt.size_bound)
        tri.flags[ids] = flags
        tri.exempt[ids] = exempt
        # curve edges of new triangles: encroached by the opposite site?
        if tri.C[ids].any():
            self._mark_encroached(T, tri.C[ids])
        return ids

    def _mark_encroached(self, T: np.ndarray, curve_sides: np.ndarray) -> None:
        """Add to the registry's encroached set the curve edges of the triangles ``T`` (k, 3)
        (where ``curve_sides`` (k, 3) is True) that the triangle's opposite site encroaches."""
        tri = self.tri
        tk, ik = np.nonzero(curve_sides)
        found = [(self.edges.get(key(int(T[t, (i + 1) % 3]), int(T[t, (i + 2) % 3]))), int(T[t, i]))
                 for t, i in zip(tk, ik)]
        found = [(e, w) for e, w in found if e is not None and w not in (e.a, e.b)]
        if not found:
            return
        es = [e for e, _ in found]
        w = np.asarray([w for _, w in found], dtype=np.int64)
        hit = self.edges.encroached_by(es, tri.P[w], tri.M[w], tri.P, tri.M)
        self.edges.encroached.update(key(e.a, e.b) for e, h in zip(es, hit) if h)

    def _fallback_vertices(self, bad: np.ndarray, Pt, Mt, opp, q, r2, ok) -> None:
        """All real vertices of the failed triples; keep the one no opposite site is closer to.

        Fills ``q``, ``r2``, ``ok`` in place at the rows ``bad``.
        """
        self.stats["fallback_vertices"] += len(bad)
        roots = voronoi_vertices_all_roots_batch(Pt[bad], Mt[bad])          # (k, 4, 2)
        tri = self.tri
        P3, M3, opp3 = Pt[bad], Mt[bad], opp[bad]
        finite = np.isfinite(roots).all(axis=2)                              # (k, 4)
        R = np.where(finite[..., None], roots, 0.0)
        rr = np.mean([dist2(R, P3[:, None, i], M3[:, None, i]) for i in range(3)], axis=0)  # (k, 4)
        intr = np.zeros(rr.shape, dtype=np.int64)
        for j in range(3):
            w = opp3[:, j]
            has = w >= 0
            wj = np.maximum(w, 0)
            d = dist2(R, tri.P[wj][:, None], tri.M[wj][:, None])
            intr += (has[:, None] & (d < rr * (1 - criteria.TIE))).astype(np.int64)
        far = np.hypot(*(R - P3.mean(axis=1)[:, None]).transpose(2, 0, 1))
        # best root: fewest intruders, then nearest the sites (lexicographic, as a sort key)
        score = np.where(finite, intr * (1.0 + far.max(initial=0.0) * 4.0 + 1.0) + far, np.inf)
        pick = np.argmin(score, axis=1)
        rows = np.arange(len(bad))
        good = np.isfinite(score[rows, pick])
        k = bad[good]
        q[k], r2[k], ok[k] = R[rows, pick][good], rr[rows, pick][good], True

    def _node_curves(self, T: np.ndarray) -> np.ndarray:
        """The input curve of each site of ``T`` (-1: none), shaped as ``T``."""
        return np.asarray(self.site_curve, dtype=np.int64)[T]

    # ----------------------------------------------------------------- flips
    def flip_pass(self) -> None:
        """Lawson flips of the triangles made since the last pass (:mod:`.flips`: the
        averaged-metric in-circle test, in vectorised rounds), then the evaluation of the
        triangles that survive.  What remains non-dual by the exact test is left to the
        violator loop."""
        self._flip_rounds()
        self.evaluate_pending()

    def _flip_rounds(self) -> None:
        """The flips of :meth:`flip_pass`, without evaluating the triangles they make."""
        self.stats["flips"] += flip_rounds(self.tri, self.tri.pending, self.opt.flip_rounds)

    # ----------------------------------------------------------------- insertion
    def split_edges(self, keys: Sequence[Key]) -> int:
        """Split several curve edges (metric evaluated once for all split points); returns
        how many were split."""
        keys = [k for k in keys if k in self.edges]
        if not keys:
            return 0
        pts = [self.edges.split_point(self.edges[k], self.tri.P, self.tri.M) for k in keys]
        Mz = self._metric(np.asarray([z for _, z in pts]))
        return sum(self._split(k, t, z, m) is Outcome.DONE for k, (t, z), m in zip(keys, pts, Mz))

    def _split(self, k: Key, t: float, z: np.ndarray, Mz: np.ndarray) -> Outcome:
        """Insert z = curve(t) (tensor Mz), splitting curve edge ``k``: DONE, DEFERRED (its
        cavity reached a triangle made this round) or REFUSED (why is kept by the registry)."""
        e = self.edges[k]
        tri = self.tri
        seeds = tri.triangles_of_edge(e.a, e.b)
        present = bool(seeds)
        if not present:  # initial phase: the piece is not an edge yet; locate from an end
            try:
                seeds = [tri.locate(z, int(tri.vert_tri[e.a]), cross_curves=True)]
            except (Blocked, Refused):
                seeds = [int(tri.vert_tri[e.a])]
        try:
            s, _ = tri.insert(z, Mz, seeds, split_edge=(e.a, e.b) if present else None)
        except Deferred:
            self.stats["deferred"] += 1
            return Outcome.DEFERRED
        except (Blocked, Refused) as exc:
            self.stats["refused"] += 1
            self.edges.refused(k, str(exc) if isinstance(exc, Refused) else "blocked by a curve edge")
            return Outcome.REFUSED
        self.site_curve.append(e.curve)
        self.site_param.append(t)
        self.edges.split(k, s, t)
        self.stats["curve_splits"] += 1
        return Outcome.DONE

    def violator_point(self, t: int) -> np.ndarray:
        """The point to insert for bad triangle t: where one of its arcs leaves its wedge,
        else its Voronoi vertex (the centroid if it has none)."""
        tri = self.tri
        if t in self.wedge_points:
            return self.wedge_points[t].copy()
        return tri.V[t].copy() if tri.vstate[t] == 1 else tri.P[tri.T[t]].mean(axis=0)

    def insert_violator(self, t: int, q: np.ndarray, Mq: np.ndarray) -> Outcome:
        """Insert q (tensor Mq) for bad triangle t, or split the curve it would encroach.

        If q cannot go in (its anisotropic cavity cannot be made valid, or it lies behind a
        curve edge too short to split), the triangle's centroid is inserted with the smallest
        cavity instead; if that fails too, the short edge is split after all, so that every
        violator makes progress.  A violator that none of this helps is ``refused``.
        Returns DONE, DEFERRED, FAILED_SPLIT or REFUSED.
        """
        first, spared = self._try_insert(t, q, Mq, home=None, grow=True)
        outcome = first
        if outcome in RETRY:
            tri = self.tri
            c = tri.P[tri.T[t]].mean(axis=0)
            outcome, _ = self._try_insert(t, c, self._metric(c)[0], home=int(t), grow=False)
            if outcome in RETRY and first is Outcome.SPARED:
                outcome = Outcome.DONE if self.split_edges([spared]) > 0 else Outcome.FAILED_SPLIT
                self.stats["spared_splits"] += 1
        if outcome in RETRY:
            self.refused.add(int(t))
            self.stats["refused"] += 1
            return Outcome.REFUSED
        return outcome

    def _try_insert(self, t: int, q: np.ndarray, Mq: np.ndarray, home: Optional[int], grow: bool
                    ) -> Tuple[Outcome, Optional[Key]]:
        """One attempt to insert q for violator t, starting the cavity at ``home`` (located
        from t when None); returns the outcome and, when SPARED, the short edge q lies behind."""
        tri = self.tri
        try:
            if home is None:
                home = tri.locate(q, int(t))
            cav, boundary = tri.cavity(q, Mq, [home], grow=grow)
        except Deferred:
            self.stats["deferred"] += 1
            return Outcome.DEFERRED, None
        except Blocked as blk:
            # q lies beyond a curve edge: split it, once per triangle (a triangle whose
            # vertex is not its own, far behind the boundary, would otherwise split the same
            # edge again and again) and only if the edge is not already short; otherwise the
            # caller falls back to the centroid
            k = key(*blk.edge)
            if k not in self.edges or t in self.blocked_once:
                return Outcome.REFUSED, None
            if self._short_curve_edge(*blk.edge):
                return Outcome.SPARED, k
            self.blocked_once.add(int(t))
            return (Outcome.DONE if self.split_edges([k]) > 0 else Outcome.FAILED_SPLIT), None
        except Refused:
            return Outcome.REFUSED, None
        hit = self._encroached_curve(q, Mq, cav, boundary)
        if hit is not None:
            # when the edge cannot be split, the caller may try another point
            return (Outcome.DONE if self.split_edges([hit]) > 0 else Outcome.REFUSED), None
        try:
            nonlocal_point = grow and bool(tri.flags[t] & criteria.NONLOCAL)
            tri.fill_cavity(q, Mq, cav, boundary, separation=NONLOCAL_SEPARATION if nonlocal_point else 0.0)
        except Refused:
            return Outcome.REFUSED, None
        self._add_free_sites(1)
        self.stats["inserted"] += 1
        return Outcome.DONE, None

    def _short_curve_edge(self, a: int, b: int) -> bool:
        """Is curve edge (a, b) shorter than ``BLOCKED_SPLIT_MIN`` in both end metrics?"""
        P, M = self.tri.P, self.tri.M
        return max(float(dist2(P[a], P[b], M[a])), float(dist2(P[a], P[b], M[b]))) < BLOCKED_SPLIT_MIN ** 2

    def _encroached_curve(self, q: np.ndarray, Mq: np.ndarray, cav: List[int],
                          boundary) -> Optional[Key]:
        """A curve edge near the cavity that a site at q would encroach, or None: the first,
        in the order of the cavity's boundary, then of the stars of its curve sites (sorted),
        of the curve edges there (tested together, :meth:`.CurveEdgeRegistry.encroached_by`)."""
        tri = self.tri
        near: Dict[Key, CurveEdge] = {}
        for a, b, _, cflag in boundary:
            if cflag:
                k = key(a, b)
                if k in self.edges:
                    near.setdefault(k, self.edges[k])
        for v in sorted({int(v) for tt in cav for v in tri.T[tt]}):
            if self.site_curve[v] < 0:
                continue
            for u in tri.star(v):
                for i in range(3):
                    if tri.C[u, i]:
                        k = key(int(tri.T[u, (i + 1) % 3]), int(tri.T[u, (i + 2) % 3]))
                        if k in self.edges:
                            near.setdefault(k, self.edges[k])
        if not near:
            return None
        hit = self.edges.encroached_by(list(near.values()), np.broadcast_to(q, (len(near), 2)),
                                       np.broadcast_to(Mq, (len(near), 2, 2)), tri.P, tri.M)
        return next((k for k, h in zip(near, hit) if h), None)

    # ----------------------------------------------------------------- phases
    def recover_curves(self) -> None:
        """Seed step 1: split curve pieces until each is an edge of the dual and flag them;
        then remove the triangles outside the domain (:func:`.regions.drop_outside`)."""
        self._enter(Phase.SEEDED, Phase.RECOVERED)
        self._recover_edges()
        regions.drop_outside(self.tri, self.edges, self.domain)

    def _recover_edges(self) -> None:
        """The recovery of :meth:`recover_curves`, without dropping the outside."""
        tri = self.tri
        for _ in range(200):
            self.flip_pass()
            keys = list(self.edges.keys())
            t, i, found = sides_on(tri.T, tri.live_ids(), keys)
            tri.C[t, i] = True
            missing = [k for k, f in zip(keys, found) if not f]
            if not missing:
                return
            self.split_edges(missing)
            if tri.n > self.opt.max_sites:
                raise SiteBudgetError(f"recovering the curves needed more than max_sites={self.opt.max_sites} sites")
        raise RefinementError("could not make every curve piece an edge of the triangulation")

    def refine(self) -> None:
        """Seed step 2: insert violators (or split what they encroach) until none is left.

        Each round chains the two refinement levels as CGAL's Mesh_2 does, curve edges before
        faces: first every encroached curve edge is split (:meth:`_refine_curve_edges`), then
        the violators found at the start of the round are treated, largest Voronoi radius
        first (:meth:`_refine_faces`), each inserted or turned into the split of the curve
        edge it would encroach."""
        self._enter(Phase.RECOVERED, Phase.REFINED)
        tri = self.tri
        while True:
            bad = self._start_round()
            if not self.edges.encroached and not len(bad):
                if any(tri.alive[t] and tri.flags[t] != 0 for t in self.refused):
                    # violators refused earlier are still there: their surroundings have
                    # changed since, so each gets one more try (a round that makes no
                    # progress stops the run below)
                    self.refused.clear()
                    continue
                if self.global_checks():
                    continue
                return
            progress = self._refine_curve_edges()
            bad = self._largest_first(bad)
            progress += self._refine_faces(bad)
            if tri.n > self.opt.max_sites:
                raise SiteBudgetError(f"refinement reached max_sites={self.opt.max_sites} sites "
                                      f"(min_angle={self.opt.min_angle} may be too high for this input)")
            self._report(f"refining: {tri.n} sites")
            if not progress:
                self.evaluate_pending()
                if tri.pending:
                    continue
                stuck = [int(t) for t in bad if tri.alive[t] and tri.flags[t] != 0]
                if not stuck and self.global_checks():
                    continue
                stuck += [t for t in self.refused if tri.alive[t] and tri.flags[t] != 0]
                if not stuck:
                    return
                t = stuck[0]
                names = criteria.describe(int(tri.flags[t]))
                x, y = tri.P[tri.T[t]].mean(axis=0)
                raise RefinementError(f"refinement stagnated: {len(set(stuck))} violator(s) cannot be removed, "
                                      f"e.g. a triangle at ({x:.6g}, {y:.6g}) ({', '.join(names)})")

    def _start_round(self) -> np.ndarray:
        """Count a round (``max_rounds``), flip and evaluate the new triangles, forget stale
        encroached keys; return the live violators not refused, in slot order."""
        self.stats["rounds"] += 1
        if self.stats["rounds"] > self.opt.max_rounds:
            raise RefinementError("refinement did not finish within max_rounds", mesh=None)
        self.flip_pass()
        self.edges.prune_encroached()
        tri = self.tri
        live = tri.live_ids()
        bad = live[(tri.flags[live] != 0)]
        return np.asarray([t for t in bad if t not in self.refused], dtype=np.int64)

    def _refine_curve_edges(self) -> int:
        """The curve-edge level: split every encroached curve edge (sorted keys); returns how
        many were split."""
        return self.split_edges(sorted(self.edges.encroached))

    def _largest_first(self, bad: np.ndarray) -> np.ndarray:
        """The violators ``bad`` still alive, largest Voronoi radius first (stable): big
        triangles are refined before small ones."""
        tri = self.tri
        r2 = np.where(np.isfinite(tri.R2[bad]), tri.R2[bad], np.inf)
        bad = bad[np.argsort(-r2, kind="stable")]
        return bad[tri.alive[bad]]

    def _refine_faces(self, bad: np.ndarray) -> int:
        """The face level: each violator of ``bad`` in turn, while it and its neighbours are
        untouched this round, is inserted (:meth:`insert_violator`); returns how many attempts
        ended ``DONE``."""
        tri = self.tri
        progress = 0
        qs = np.asarray([self.violator_point(int(t)) for t in bad]).reshape(-1, 2)
        Mqs = self._metric(qs) if len(qs) else np.zeros((0, 2, 2))
        for k, (t, q, Mq) in enumerate(zip(bad, qs, Mqs)):
            if k % REPORT_EVERY == REPORT_EVERY - 1:   # long rounds stay cancellable
                self._report(f"refining: {tri.n} sites")
            # a neighbour changed this round: its cavity would reach fresh triangles
            nb = tri.N[t]
            if tri.alive[t] and tri.alive[nb[nb >= 0]].all():
                n0 = tri.n
                progress += self.insert_violator(int(t), q, Mq) is Outcome.DONE
                if tri.n > n0:
                    cause = criteria.cause(int(tri.flags[t]))
                    self.stats["by_" + cause] = self.stats.get("by_" + cause, 0) + 1
        return progress

    def global_checks(self) -> bool:
        """Sound searches over all sites (:mod:`.global_checks`) for what the local tests
        missed: flags the triangles with an intruded vertex ``NONLOCAL``, marks the curve
        edges a foreign site encroaches, stores where arcs leave their wedges (``WEDGE``).
        Returns True if anything was found; 50 passes that all find something stop the run."""
        self.stats["global_passes"] += 1
        tri = self.tri
        index = SiteIndex(tri.P[: tri.n], tri.M[: tri.n])
        found = False
        hit = global_checks.intruded_vertices(tri, index, self.cleared)
        if len(hit):
            tri.flags[hit] |= NONLOCAL
            found = True
        for k in global_checks.encroached_edges(tri, self.edges, index, self.cleared):
            self.edges.encroached.add(k)
            found = True
        points = global_checks.arc_wedge_points(tri, self.edges, index, self.cleared)
        if points is not None:
            new = False
            for t, z in points:
                if t not in self.wedge_points:
                    self.wedge_points[t] = z
                    tri.flags[t] |= WEDGE
                    new = True
            self.stats["arc_wedge_violators"] = self.stats.get("arc_wedge_violators", 0) + int(new)
            found |= new
        self.cleared.finish(tri)
        if found and self.stats["global_passes"] > 50:
            raise RefinementError(self._stuck_message())
        return found

    def _stuck_message(self) -> str:
        """Why refinement cannot finish: the curve edges that stay encroached (where, on
        which curves, why their splits were refused), else the count of other violators."""
        stuck = sorted(k for k in self.edges.encroached if k in self.edges)
        if not stuck:
            return "refinement cannot finish: the global checks keep finding violators"
        tri = self.tri
        k = next((k for k in stuck if k in self.edges.refusals), stuck[0])
        e = self.edges[k]
        x, y = np.asarray(self.domain.curves[e.curve].point(0.5 * (e.ta + e.tb)), dtype=float).reshape(2)
        curves = sorted({self.edges[j].curve for j in stuck})
        why = self.edges.refusals.get(k, "the edge is encroached again after every split")
        return (f"refinement cannot finish: {len(stuck)} curve edge(s) stay encroached (curves "
                f"{', '.join(map(str, curves))}), e.g. on curve {e.curve} near ({x:.6g}, {y:.6g}), "
                f"{float(np.linalg.norm(tri.P[e.a] - tri.P[e.b])):.3g} long; splitting it was refused: {why}")

    # ----------------------------------------------------------------- result
    def result(self) -> RefineResult:
        tri = self.tri
        labels = regions.classify(tri, self.edges, self.domain)
        live = tri.live_ids()
        keep = live[labels[live] >= 0]
        return RefineResult(tri=tri, edges=self.edges.edges, site_curve=np.asarray(self.site_curve),
                            site_param=np.asarray(self.site_param, dtype=float), triangles=tri.T[keep].copy(),
                            regions=labels[keep], exempt=tri.exempt[keep].copy(), stats=dict(self.stats))
