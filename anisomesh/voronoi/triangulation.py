"""The array-based dual triangulation that Voronoi refinement maintains.

Sites live in growable numpy arrays (positions ``P``, tensors ``M``); triangles in ``T``
(vertex triples, counter-clockwise), ``N`` (``N[t, i]`` is the triangle across the edge
opposite vertex i, -1 for none) and ``C`` (that edge is a curve edge, never flipped or
crossed by a cavity).  Triangle slots are append-only: a triangle never changes once made
(a flip or an insertion kills triangles and appends new ones), so any per-triangle figure
computed once (Voronoi vertex, quality flags) stays true for the slot's whole life.
Neighbour links are always re-made by matching edge vertices, never from old slot ids.
"""
from __future__ import annotations

from typing import Dict, Iterable, List, Optional, Sequence, Set, Tuple

import numpy as np

from .predicates import dist2

Edge = Tuple[int, int]


class Blocked(Exception):
    """A walk or a cavity met a curve edge it may not cross: ``edge`` = (u, v) site ids."""

    def __init__(self, edge: Edge):
        super().__init__(edge)
        self.edge = edge


class Deferred(Exception):
    """A cavity reached a triangle whose Voronoi vertex is not computed yet (made this round)."""


class Refused(Exception):
    """An insertion cannot be done (cavity not star-shaped, site too close to another)."""


class DualTriangulation:
    """Triangulation of a growing site set with per-triangle Voronoi vertices and criteria.

    ``V[t]`` and ``R2[t]`` are the Voronoi vertex and common squared metric distance of
    triangle t; ``vstate[t]`` is 0 (not computed yet), 1 (vertex found) or 2 (the three
    sites have no acceptable common vertex).  ``flags[t]`` holds the violation bits of
    :mod:`.criteria` (0: good, or not evaluated yet) and ``exempt[t]`` whether its poor
    angles are forced by small input angles; the refiner fills them when it evaluates t.
    """

    def __init__(self, points: np.ndarray, metrics: np.ndarray, triangles: np.ndarray):
        n = len(points)
        self.n = n
        self.P = np.zeros((max(16, 2 * n), 2))
        self.M = np.zeros((max(16, 2 * n), 2, 2))
        self.P[:n], self.M[:n] = points, metrics
        self.vert_tri = np.full(len(self.P), -1, dtype=np.int64)
        self.m = 0
        cap = max(32, 4 * len(triangles))
        self.T = np.zeros((cap, 3), dtype=np.int64)
        self.N = np.full((cap, 3), -1, dtype=np.int64)
        self.C = np.zeros((cap, 3), dtype=bool)
        self.alive = np.zeros(cap, dtype=bool)
        self.V = np.full((cap, 2), np.nan)
        self.R2 = np.full(cap, np.nan)
        self.vstate = np.zeros(cap, dtype=np.int8)
        self.flags = np.zeros(cap, dtype=np.int16)
        self.exempt = np.zeros(cap, dtype=bool)
        self.pending: List[int] = []
        self._add_triangles(np.asarray(triangles, dtype=np.int64).reshape(-1, 3))
        self._link_all()

    # ------------------------------------------------------------------ storage
    def _grow_sites(self, need: int) -> None:
        if need <= len(self.P):
            return
        cap = max(need, 2 * len(self.P))
        for name in ("P", "M", "vert_tri"):
            old = getattr(self, name)
            new = np.zeros((cap,) + old.shape[1:], dtype=old.dtype)
            if name == "vert_tri":
                new[:] = -1
            new[: len(old)] = old
            setattr(self, name, new)

    def _grow_triangles(self, need: int) -> None:
        if need <= len(self.T):
            return
        cap = max(need, 2 * len(self.T))
        fills = {"T": 0, "N": -1, "C": False, "alive": False, "V": np.nan, "R2": np.nan, "vstate": 0,
                 "flags": 0, "exempt": False}
        for name, fill in fills.items():
            old = getattr(self, name)
            new = np.full((cap,) + old.shape[1:], fill, dtype=old.dtype)
            new[: len(old)] = old
            setattr(self, name, new)

    def add_site(self, p: np.ndarray, M: np.ndarray) -> int:
        """Append a site (position, tensor); returns its id.  Not yet in any triangle."""
        self._grow_sites(self.n + 1)
        i = self.n
        self.P[i], self.M[i] = p, M
        self.n += 1
        return i

    def _add_triangles(self, tris) -> List[int]:
        """Append triangles (a sequence of vertex triples or a (k, 3) array); returns their ids."""
        k = len(tris)
        self._grow_triangles(self.m + k)
        ids = list(range(self.m, self.m + k))
        if k:
            arr = np.asarray(tris, dtype=np.int64)
            self.T[self.m:self.m + k] = arr
            self.N[self.m:self.m + k] = -1
            self.C[self.m:self.m + k] = False
            self.alive[self.m:self.m + k] = True
            self.vstate[self.m:self.m + k] = 0
            self.vert_tri[arr.ravel()] = np.repeat(np.arange(self.m, self.m + k), 3)
        self.m += k
        self.pending.extend(ids)
        return ids

    def _link_all(self) -> None:
        """Neighbour links of all live triangles from scratch, by matching edge vertices."""
        ids = np.flatnonzero(self.alive[: self.m])
        tri = self.T[ids]
        a = np.concatenate([tri[:, 1], tri[:, 2], tri[:, 0]])
        b = np.concatenate([tri[:, 2], tri[:, 0], tri[:, 1]])
        owner = np.concatenate([ids, ids, ids])
        slot = np.repeat([0, 1, 2], len(ids))
        k1, k2 = half_edge_twins(a, b, max(self.n, 1))
        self.N[owner, slot] = -1
        self.N[owner[k1], slot[k1]] = owner[k2]
        self.N[owner[k2], slot[k2]] = owner[k1]

    # ------------------------------------------------------------------ queries
    def live_ids(self) -> np.ndarray:
        return np.flatnonzero(self.alive[: self.m])

    def edge_index(self, t: int, u: int, v: int) -> int:
        """Index i of the edge {u, v} of triangle t (the edge opposite vertex i)."""
        tt = self.T[t]
        for i in range(3):
            a, b = tt[(i + 1) % 3], tt[(i + 2) % 3]
            if (a == u and b == v) or (a == v and b == u):
                return i
        raise KeyError((t, u, v))

    def triangles_of_edge(self, u: int, v: int) -> List[int]:
        """Live triangles having edge {u, v} (0, 1 or 2 of them)."""
        out = []
        for t in self.star(u):
            tt = self.T[t]
            if v in (tt[0], tt[1], tt[2]):
                out.append(t)
        return out

    def star(self, v: int) -> List[int]:
        """Live triangles around site v, in rotation order (open fans end at the hull/cuts)."""
        t0 = int(self.vert_tri[v])
        if t0 < 0 or not self.alive[t0]:
            raise KeyError(f"site {v} has no live triangle")
        T, N = self.T, self.N
        out = [t0]
        t = t0
        for _ in range(100000):
            i = 0 if T[t, 0] == v else (1 if T[t, 1] == v else 2)
            u = int(N[t, (i + 1) % 3])
            if u == t0:
                return out
            if u < 0:
                break
            out.append(u)
            t = u
        t = t0
        for _ in range(100000):
            i = 0 if T[t, 0] == v else (1 if T[t, 1] == v else 2)
            u = int(N[t, (i + 2) % 3])
            if u < 0:
                break
            out.append(u)
            t = u
        return out

    def locate(self, q: np.ndarray, t: int, max_steps: int = 100000, cross_curves: bool = False) -> int:
        """Triangle containing q, by a visibility walk from t that never crosses a curve edge
        (unless ``cross_curves``).

        Raises :class:`Blocked` with the curve edge (or hull edge, as (u, v) with the
        neighbour -1) that separates q from t.
        """
        P, T, N, C = self.P, self.T, self.N, self.C
        qx, qy = float(q[0]), float(q[1])
        prev = -1
        t = int(t)
        for _ in range(max_steps):
            tt = T[t].tolist()
            xy = P[tt].tolist()
            moved = False
            for k in range(3):
                i = (k + t) % 3  # rotate the start edge: avoids cycling in degenerate walks
                (ax, ay), (bx, by) = xy[(i + 1) % 3], xy[(i + 2) % 3]
                if (bx - ax) * (qy - ay) - (by - ay) * (qx - ax) < 0.0:
                    u = int(N[t, i])
                    if u == prev and k < 2:
                        continue
                    if u < 0 or (C[t, i] and not cross_curves):
                        raise Blocked((tt[(i + 1) % 3], tt[(i + 2) % 3]))
                    prev, t = t, u
                    moved = True
                    break
            if not moved:
                return t
        raise Refused("point location did not converge")

    # ------------------------------------------------------------------ changes
    def replace(self, old: Iterable[int], new: Sequence[Tuple[int, int, int]],
                constrained: Set[Edge] = frozenset()) -> List[int]:
        """Kill triangles ``old`` and add ``new`` covering the same region.

        Links across the old region's boundary keep their curve flag; edges inside the new
        set are linked by matching vertices; edges listed in ``constrained`` (either
        orientation) become curve edges.
        """
        old = [int(t) for t in old]
        oldset = set(old)
        boundary: Dict[Edge, Tuple[int, bool]] = {}
        for tt, nn, cc in zip(self.T[old].tolist(), self.N[old].tolist(), self.C[old].tolist()):
            for i in range(3):
                if nn[i] not in oldset:
                    boundary[(tt[(i + 1) % 3], tt[(i + 2) % 3])] = (nn[i], cc[i])
        self.alive[old] = False
        ids = self._add_triangles(new)
        links = [[-1, -1, -1] for _ in ids]
        flags = [[False, False, False] for _ in ids]
        outer: List[Tuple[int, int, int, int]] = []   # (outer triangle, a, b, new triangle)
        inner: Dict[Edge, Tuple[int, int]] = {}
        for k, tt in enumerate(new):
            for i in range(3):
                a, b = tt[(i + 1) % 3], tt[(i + 2) % 3]
                hit = boundary.get((a, b))
                if hit is not None:
                    u, cflag = hit
                    links[k][i] = u
                    flags[k][i] = cflag
                    if u >= 0:
                        outer.append((u, a, b, ids[k]))
                    continue
                if (a, b) in constrained or (b, a) in constrained:
                    flags[k][i] = True
                mate = inner.pop((b, a), None)
                if mate is not None:
                    m, j = mate
                    links[k][i] = ids[m]
                    links[m][j] = ids[k]
                else:
                    inner[(a, b)] = (k, i)
        if ids:
            self.N[ids] = links
            self.C[ids] = flags
        if outer:
            us = [o[0] for o in outer]
            # the slot of the outer triangle facing edge (a, b): its third vertex's
            slots = [0 if tu[0] != a and tu[0] != b else (1 if tu[1] != a and tu[1] != b else 2)
                     for tu, (_, a, b, _) in zip(self.T[us].tolist(), outer)]
            self.N[us, slots] = [o[3] for o in outer]
        return ids

    def add_vertex(self, v: int, t: int) -> None:
        """Make site ``v`` (already in ``P``, in no triangle) a vertex: split the triangle
        that contains it, found by a walk from triangle ``t``, in three, or the two
        triangles of the edge it lies on in four.  No Delaunay or curve test: the caller
        flips afterwards (this mends what Qhull left out of the initial triangulation)."""
        q = self.P[v]
        t = self.locate(q, t, cross_curves=True)
        tt = self.T[t].tolist()
        area = [_orient(self.P[tt[(i + 1) % 3]], self.P[tt[(i + 2) % 3]], q) for i in range(3)]
        i = int(np.argmin(area))
        a, b = tt[(i + 1) % 3], tt[(i + 2) % 3]
        u = int(self.N[t, i])
        if area[i] > _area_eps(self.P[a], self.P[b]) or u < 0:
            self.replace([t], [(tt[1], tt[2], v), (tt[2], tt[0], v), (tt[0], tt[1], v)])
            return
        c = int(self.T[u].sum()) - a - b       # q on edge (a, b): split it and both sides
        self.replace([t, u], [(tt[i], a, v), (b, tt[i], v), (a, c, v), (c, b, v)])

    def flip_many(self, t: np.ndarray, i: np.ndarray) -> np.ndarray:
        """Flip, all at once, the edges opposite vertex ``i[k]`` of triangles ``t[k]``.

        Triangle t = (p, a, b) and its neighbour u = (w, b, a) become (p, a, w) and
        (p, w, b).  The quadrilaterals must be disjoint (no triangle in two of them); edges
        that are curve edges, hull edges or whose quadrilateral is not strictly convex are
        skipped.  Quadrilaterals may be adjacent: the links of the new triangles and of the
        live triangles around them are re-made by matching edge vertices.  Returns the
        ``(k, 2)`` pairs of new triangle ids of the flips done (k <= len(t)).
        """
        t = np.asarray(t, dtype=np.int64)
        i = np.asarray(i, dtype=np.int64)
        T, N, C, P = self.T, self.N, self.C, self.P
        u = N[t, i]
        ok = (u >= 0) & ~C[t, i]
        t, i, u = t[ok], i[ok], u[ok]
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        p, a, b = T[t, i], T[t, i1], T[t, i2]
        Tu = T[u]
        j = np.argmax((Tu != a[:, None]) & (Tu != b[:, None]), axis=1)
        w = Tu[np.arange(len(u)), j]
        convex = (orient_rows(P[p], P[a], P[w]) > 0) & (orient_rows(P[p], P[w], P[b]) > 0)
        t, i, i1, i2, u, j, p, a, b, w = (x[convex] for x in (t, i, i1, i2, u, j, p, a, b, w))
        k = len(t)
        if not k:
            return np.zeros((0, 2), dtype=np.int64)
        j1, j2 = (j + 1) % 3, (j + 2) % 3
        # curve flags of the four outer edges travel with them
        c_bp, c_pa, c_aw, c_wb = C[t, i1], C[t, i2], C[u, j1], C[u, j2]
        outer = np.unique(np.concatenate([N[t, i1], N[t, i2], N[u, j1], N[u, j2]]))
        self.alive[t] = False
        self.alive[u] = False
        new = np.empty((2 * k, 3), dtype=np.int64)
        new[0::2] = np.column_stack([p, a, w])
        new[1::2] = np.column_stack([p, w, b])
        ids = np.asarray(self._add_triangles(new), dtype=np.int64)
        C = self.C  # the arrays may have grown
        C[ids[0::2]] = np.column_stack([c_aw, np.zeros(k, dtype=bool), c_pa])
        C[ids[1::2]] = np.column_stack([c_wb, c_bp, np.zeros(k, dtype=bool)])
        outer = outer[outer >= 0]
        self._relink(ids, outer[self.alive[outer]])
        return ids.reshape(k, 2)

    def _relink(self, new: np.ndarray, around: np.ndarray) -> None:
        """Links of the ``new`` triangles, and of the live triangles ``around`` them that
        pointed to a killed one, by matching edge vertices within the two sets."""
        S = np.concatenate([new, around])
        TS = self.T[S]
        a = np.concatenate([TS[:, 1], TS[:, 2], TS[:, 0]])
        b = np.concatenate([TS[:, 2], TS[:, 0], TS[:, 1]])
        owner = np.tile(S, 3)
        slot = np.repeat(np.arange(3), len(S))
        n = max(self.n, 1)
        key = a * n + b
        order = np.argsort(key)
        sk = key[order]
        pos = np.minimum(np.searchsorted(sk, b * n + a), len(sk) - 1)
        partner = np.where(sk[pos] == b * n + a, owner[order][pos], -1)
        is_new = np.tile(np.arange(len(S)) < len(new), 3)
        N = self.N
        stale = ~is_new & (N[owner, slot] >= 0)
        stale[stale] = ~self.alive[N[owner[stale], slot[stale]]]
        upd = is_new | stale
        N[owner[upd], slot[upd]] = partner[upd]

    def cavity(self, q: np.ndarray, Mq: np.ndarray, seeds: Sequence[int],
               removed_edge: Optional[Edge] = None, grow: bool = True
               ) -> Tuple[List[int], List[Tuple[int, int, int, bool]]]:
        """Bowyer-Watson cavity of a new site q (tensor Mq), grown from ``seeds``.

        A triangle joins when q is closer, in q's metric, to its Voronoi vertex than the
        vertex's owners are; the search never crosses curve edges (except ``removed_edge``,
        the curve edge being split; ``grow=False`` keeps just the seeds).  The cavity is then
        enlarged until it is star-shaped from q.  Returns the cavity and its boundary edges
        ``(a, b, outer, curve_flag)``.
        Raises :class:`Deferred` when a needed triangle has no vertex yet and
        :class:`Blocked` when star-shape needs a curve edge removed.
        """
        cav: List[int] = list(dict.fromkeys(seeds))
        inside = set(cav)
        stack = list(cav) if grow else []
        V, R2, vstate, N, C, T = self.V, self.R2, self.vstate, self.N, self.C, self.T
        rem = None if removed_edge is None else frozenset(removed_edge)

        def may_cross(t: int, i: int) -> bool:
            if not C[t, i]:
                return True
            return rem is not None and frozenset((int(T[t, (i + 1) % 3]), int(T[t, (i + 2) % 3]))) == rem

        qx, qy = float(q[0]), float(q[1])
        m00, m01, m11 = float(Mq[0, 0]), float(Mq[0, 1] + Mq[1, 0]), float(Mq[1, 1])
        while stack:
            t = stack.pop()
            for i, u in enumerate(N[t].tolist()):
                if u < 0 or u in inside or not may_cross(t, i):
                    continue
                st = vstate[u]
                if st == 0:
                    raise Deferred()
                if st == 1:
                    vx, vy = V[u].tolist()
                    dx, dy = vx - qx, vy - qy
                    if m00 * dx * dx + m01 * dx * dy + m11 * dy * dy < R2[u]:
                        inside.add(u)
                        cav.append(u)
                        stack.append(u)
        seedset = set(seeds)
        excluded: Set[int] = set()
        for _ in range(10 * len(cav) + 10):
            boundary = []
            bad = None
            for t in cav:
                tt = T[t]
                for i in range(3):
                    u = int(N[t, i])
                    if u in inside:
                        continue
                    a, b = int(tt[(i + 1) % 3]), int(tt[(i + 2) % 3])
                    if rem is not None and frozenset((a, b)) == rem:
                        continue
                    boundary.append((a, b, u, bool(C[t, i])))
                    if bad is None and _orient(self.P[a], self.P[b], q) <= _area_eps(self.P[a], self.P[b]):
                        bad = (a, b, u, bool(C[t, i]), t)
            if bad is None:
                if excluded:
                    cav = self._connected_part(cav, inside, seeds)
                    if len(cav) != len(inside):
                        inside = set(cav)
                        continue
                lost = self._swallowed(cav, boundary, rem, seedset)
                if lost is None:
                    return cav, boundary
                # a site (an end of the split edge, the free end of a dangling curve, or a
                # site the anisotropic cavity closed around) would vanish inside the cavity:
                # give up one of its triangles so it stays on the boundary
                inside.discard(lost)
                cav.remove(lost)
                excluded.add(lost)
                continue
            a, b, u, cflag, owner = bad
            if not cflag and u >= 0 and u not in excluded:
                if vstate[u] == 0:
                    raise Deferred()
                inside.add(u)
                cav.append(u)
            elif owner not in seedset:
                # the edge may not go: give up the triangle behind it instead
                inside.discard(owner)
                cav.remove(owner)
                excluded.add(owner)
            elif u < 0 or cflag:
                raise Blocked((a, b))
            else:
                raise Refused("cavity cannot be made star-shaped")
        raise Refused("cavity did not become star-shaped")

    def _swallowed(self, cav: List[int], boundary, rem, seedset: Set[int]) -> Optional[int]:
        """A non-seed cavity triangle at a site that is not on the cavity's boundary (the
        ends of the split edge ``rem`` first), or None; Refused when only seeds hold it."""
        on_boundary = {e[0] for e in boundary} | {e[1] for e in boundary}
        inner = {int(v) for t in cav for v in self.T[t]} - on_boundary
        if not inner:
            return None
        v = min(inner, key=lambda x: (rem is None or x not in rem, x))
        around = [t for t in cav if t not in seedset and v in self.T[t].tolist()]
        if around:
            return around[0]
        if rem is not None and v in rem:
            raise Refused("the split would swallow an end of the curve edge")
        raise Refused("cavity would swallow a site")

    def _connected_part(self, cav: List[int], inside: Set[int], seeds: Sequence[int]) -> List[int]:
        """The triangles of the cavity connected to its seeds (through shared edges)."""
        keep = {int(s) for s in seeds}
        stack = list(keep)
        while stack:
            t = stack.pop()
            for u in self.N[t]:
                u = int(u)
                if u in inside and u not in keep:
                    keep.add(u)
                    stack.append(u)
        return [t for t in cav if t in keep]

    def insert(self, q: np.ndarray, Mq: np.ndarray, seeds: Sequence[int],
               split_edge: Optional[Edge] = None) -> Tuple[int, List[int]]:
        """Insert site q; returns (site id, new triangles).

        ``split_edge`` = (a, b): q splits that curve edge, so (a, q) and (q, b) become curve
        edges and ``seeds`` must hold the triangles of (a, b).
        """
        cav, boundary = self.cavity(q, Mq, seeds, removed_edge=split_edge)
        return self.fill_cavity(q, Mq, cav, boundary, split_edge)

    def fill_cavity(self, q: np.ndarray, Mq: np.ndarray, cav: List[int],
                    boundary: List[Tuple[int, int, int, bool]], split_edge: Optional[Edge] = None,
                    separation: float = 0.0) -> Tuple[int, List[int]]:
        """Replace a cavity (from :meth:`cavity`) by the fan of new site q over its boundary.

        Refused when q is within 1e-4 metric units of a boundary vertex in that vertex's
        metric (sites that close are one point for the predicates), or within ``separation``
        units of one in either metric."""
        verts = {int(v) for t in cav for v in self.T[t]}
        bverts = {e[0] for e in boundary} | {e[1] for e in boundary}
        if verts - bverts:
            raise Refused("cavity would swallow a site")
        loop_verts = {e[0] for e in boundary} | {e[1] for e in boundary}
        allowed = (len(boundary), len(boundary) + 1) if split_edge is not None else (len(boundary),)
        if len(loop_verts) not in allowed:  # a closed loop, or the open chain of a boundary split
            raise Refused("cavity boundary is not a simple loop")
        near = list(bverts)
        floor = max(1e-8, separation ** 2)
        if (dist2(q, self.P[near], self.M[near]) < floor).any() or (
                separation > 0.0 and (dist2(self.P[near], q, Mq) < floor).any()):
            raise Refused("new site too close to an existing site")
        s = self.add_site(q, Mq)
        new = [(a, b, s) for a, b, _, _ in boundary]
        cons: Set[Edge] = set()
        if split_edge is not None:
            cons = {(split_edge[0], s), (s, split_edge[1])}
        ids = self.replace(cav, new, cons)
        return s, ids


def _orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def half_edge_twins(a: np.ndarray, b: np.ndarray, n: int) -> Tuple[np.ndarray, np.ndarray]:
    """Pairs ``(k1, k2)`` of half-edges ``a[k] -> b[k]`` on the same undirected edge (vertex
    ids below ``n``; each edge is held by at most two half-edges in a triangulation): one
    sort of the undirected keys, twins are neighbours in it.

    Every interior edge's key occurs twice, so the sort must be stable: ``k1`` is then the
    earlier half-edge of the two, a function of the input alone.  With the default
    (introsort) the tie order came from numpy's sort implementation, which changed between
    numpy 1.24 and 2.x, and :func:`.optimise._edges` takes an edge's direction, hence which
    seed a collapse removes and the order of the rows a split appends, from ``k1``."""
    key = np.minimum(a, b) * n + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    i = np.flatnonzero(key[order[1:]] == key[order[:-1]])
    return order[i], order[i + 1]


def canonical_rows(T: np.ndarray) -> np.ndarray:
    """The triangles ``T`` in a canonical order: each row rotated (orientation kept) to start
    at its smallest vertex id, rows sorted lexicographically.  The result depends on the set
    of triangles only, not on the order a triangulator produced them in."""
    T = np.asarray(T, dtype=np.int64).reshape(-1, 3)
    if not len(T):
        return T.copy()
    k = np.argmin(T, axis=1)
    T = np.take_along_axis(T, (k[:, None] + np.arange(3)) % 3, axis=1)
    return T[np.lexsort((T[:, 2], T[:, 1], T[:, 0]))]


def orient_rows(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Twice the signed areas of triangles (a, b, c), row by row."""
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def _area_eps(a: np.ndarray, b: np.ndarray) -> float:
    """Orientation threshold below which a new triangle on edge (a, b) counts as flat."""
    d2 = float((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2)
    return 1e-12 * d2
