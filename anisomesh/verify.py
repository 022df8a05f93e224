"""The independent checks a finished mesh must pass (docs/design.md section 4).

``verify(mesh, domain, metric, min_angle=20.0)`` recomputes everything from the mesh arrays,
the exact curves and the metric: it shares no code with the engine except the all-roots
Voronoi vertex solver (:mod:`anisomesh.voronoi.conic`).  It *reports*: a broken mesh gives a
:class:`Report` with ``ok == False`` and a list of :class:`Failure`, never an exception.

Checks (``Failure.check`` names):

- ``input.*``: array shapes, indices and finiteness; the metric SPD at every node.
- ``triangulation.*``: counter-clockwise, non-degenerate triangles (area > 1e-14 size^2);
  edge-manifold with interior edges in opposite orientation; no duplicate triangles; every
  boundary edge of the triangulation is a curve edge; total and per-region area equal the
  domain's (exact, Green's theorem) area within the chord error of the boundary curve edges;
  no unused or duplicate points; region ids valid.
- ``curves.*``: every curve node on its exact curve (<= 1e-9 size); every curve edge an edge of
  the triangulation; along each input curve the edges chain contiguously over the curve's
  parameter range; every domain vertex a mesh node at its piece ends; ``curves.encroached``:
  8 samples inside each curve edge have one of its two endpoints as nearest site.
- ``delaunay.vertex``: each triangle has a Voronoi vertex (a root of the two conics: first
  the one Newton reaches from the averaged circumcentre, else every root of the all-roots
  solver) whose nearest sites, by an exact search over all nodes, are its three vertices;
  ``delaunay.wedge``: that vertex and each Voronoi arc (dual of a mesh edge, between the
  vertices of its two triangles, or from the vertex to the curve for a boundary edge) lie in
  ``wedge(v1, v2)`` of their owners.
- ``quality.angle``: every angle of every triangle, measured by each of its three vertices'
  metrics, >= ``min_angle``, except triangles exempt because of small input angles;
  ``quality.floor``: an exempt triangle's angles still reach asin((sqrt 3/2) sin(phi/2)), phi
  the smallest input angle (in the apex's metric) behind its exemption, the floor of Delaunay
  refinement with concentric shells.

Distances: site w measures ``d_w(q)^2 = (q - w)^T M_w (q - w)`` with ``M_w = metric(w)``.
"Nearest" ties are accepted within 1e-9 relative: a site w is closer than r when
``d_w < r (1 - 1e-9)``.  The exact nearest-site search (:class:`SiteIndex`) prunes with
``d_w(q)^2 >= (q - w)^T B (q - w)``: sites are grouped in buckets of similar tensors (size,
anisotropy and direction), B is a tensor below every tensor of the bucket (Loewner order),
and each bucket's KD-tree, built in coordinates where B is the identity, is queried with
radius r, so no closer site is ever missed and few farther ones are looked at.
"""
from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
from scipy.spatial import cKDTree

from .voronoi.conic import voronoi_vertex_newton_batch, voronoi_vertices_all_roots_batch

#: relative tolerance of "nearest site" ties
TIE = 1e-9
#: failures stored per check name (all are counted)
MAX_STORED = 20
#: interior samples per curve edge for the encroachment test
CURVE_SAMPLES = 8
#: triangles per chunk of the all-roots solve
ROOT_CHUNK = 20000
#: queries per chunk of the nearest-site search
QUERY_CHUNK = 20000
SMALL_INPUT_ANGLE = math.radians(60.0)


@dataclass
class Failure:
    """One failed check: ``check`` name, what is wrong, where (x, y) and which ids."""

    check: str
    message: str
    location: Optional[Tuple[float, float]] = None
    ids: Tuple[int, ...] = ()

    def to_dict(self) -> Dict[str, Any]:
        return {"check": self.check, "message": self.message,
                "location": None if self.location is None else [float(c) for c in self.location],
                "ids": [int(i) for i in self.ids]}


@dataclass
class Report:
    """Result of :func:`verify`.

    ``failures`` holds at most ``MAX_STORED`` failures per check name, ``counts`` the number
    of all failures per check name, ``figures`` the measured figures (JSON-able values).
    """

    failures: List[Failure] = field(default_factory=list)
    counts: Dict[str, int] = field(default_factory=dict)
    figures: Dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.counts

    def add(self, check: str, message: str, location: Any = None, ids: Sequence[int] = ()) -> None:
        """Count a failure; store it when fewer than ``MAX_STORED`` of its check are stored."""
        n = self.counts.get(check, 0)
        self.counts[check] = n + 1
        if n < MAX_STORED:
            loc = None if location is None else (float(location[0]), float(location[1]))
            self.failures.append(Failure(check, message, loc, tuple(int(i) for i in ids)))

    def add_many(self, check: str, mask: np.ndarray, message: Callable[[int], str],
                 location: Callable[[int], Any], ids: Callable[[int], Sequence[int]]) -> None:
        """Count every True of ``mask``; build messages only for the stored ones."""
        idx = np.flatnonzero(mask)
        if not len(idx):
            return
        n = self.counts.get(check, 0)
        for i in idx[:max(0, MAX_STORED - n)]:
            self.add(check, message(int(i)), location(int(i)), ids(int(i)))
        self.counts[check] = n + len(idx)

    def checks_failed(self) -> List[str]:
        return sorted(self.counts)

    def to_dict(self) -> Dict[str, Any]:
        return {"ok": self.ok, "counts": dict(self.counts),
                "failures": [f.to_dict() for f in self.failures],
                "figures": _jsonable(self.figures)}

    def __str__(self) -> str:
        f = self.figures
        lines = [f"anisomesh.verify: {'OK' if self.ok else 'FAILED'} -- "
                 f"{f.get('triangles', '?')} triangles, {f.get('points', '?')} points"]
        for key, label in (("angle_min", "metric angle min"), ("angle_p1", "p1"), ("angle_mean", "mean")):
            if f.get(key) is not None:
                lines.append(f"  {label:>18}: {f[key]:.3f} deg")
        if f.get("centroid_angle_min") is not None:
            lines.append(f"  centroid-metric min angle: {f['centroid_angle_min']:.3f} deg")
        if f.get("edge_length_mean") is not None:
            lines.append(f"  metric edge length: mean {f['edge_length_mean']:.3f}, p5 "
                         f"{f['edge_length_p5']:.3f}, p95 {f['edge_length_p95']:.3f}, in [1/sqrt2, sqrt2] "
                         f"{100 * f['edge_length_share']:.1f}%")
        if f.get("tau_max") is not None:
            lines.append(f"  max relative distortion over edges: {f['tau_max']:.4f}")
        if f.get("exempt") is not None:
            lines.append(f"  exempt triangles (small input angles): {f['exempt']}")
        times = ", ".join(f"{k[5:-2]} {v:.2f}s" for k, v in f.items() if k.startswith("time_"))
        if times:
            lines.append(f"  time: {times}")
        for check in self.checks_failed():
            lines.append(f"  FAIL {check}: {self.counts[check]}")
            for fl in [x for x in self.failures if x.check == check][:3]:
                where = "" if fl.location is None else f" at ({fl.location[0]:.6g}, {fl.location[1]:.6g})"
                lines.append(f"      {fl.message}{where}")
        return "\n".join(lines)


def _tup(x: Any) -> Tuple[int, ...]:
    """Ids as a tuple of Python ints (readable in messages)."""
    return tuple(int(i) for i in np.ravel(x))


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer, int)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if x is None or isinstance(x, str):
        return x
    return str(x)


# --------------------------------------------------------------------------- metric helpers

def _d2(q: np.ndarray, w: np.ndarray, M: np.ndarray) -> np.ndarray:
    """(q - w)^T M (q - w), batched over leading axes."""
    d = q - w
    return np.einsum("...i,...ij,...j->...", d, M, d)


def _lam_min(M: np.ndarray) -> np.ndarray:
    """Smallest eigenvalue of symmetric 2x2 tensors (..., 2, 2)."""
    a, b, c = M[..., 0, 0], M[..., 0, 1], M[..., 1, 1]
    return 0.5 * (a + c) - np.sqrt(0.25 * (a - c) ** 2 + b * b)


def _sqrt_spd(M: np.ndarray) -> np.ndarray:
    """Symmetric square root F (F^T F = M) of SPD 2x2 tensors."""
    w, U = np.linalg.eigh(M)
    return np.einsum("...ik,...k,...jk->...ij", U, np.sqrt(w), U)


def _generalised_eigenvalues(Ma: np.ndarray, Mb: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Smallest and largest ``lam`` with ``M_b v = lam M_a v`` for SPD tensor pairs.

    They solve ``det(M_a) lam^2 - tr(adj(M_a) M_b) lam + det(M_b) = 0``; ``lam_min`` is
    ``v^T M_b v / v^T M_a v`` minimised over v, so ``M_b >= lam_min M_a`` (Loewner order).
    """
    da = Ma[..., 0, 0] * Ma[..., 1, 1] - Ma[..., 0, 1] ** 2
    db = Mb[..., 0, 0] * Mb[..., 1, 1] - Mb[..., 0, 1] ** 2
    tr = Ma[..., 1, 1] * Mb[..., 0, 0] + Ma[..., 0, 0] * Mb[..., 1, 1] - 2 * Ma[..., 0, 1] * Mb[..., 0, 1]
    disc = np.sqrt(np.maximum(tr * tr - 4 * da * db, 0.0))
    hi = (tr + disc) / (2 * da)
    return db / (da * hi), hi


def _tau(Ma: np.ndarray, Mb: np.ndarray) -> np.ndarray:
    """Relative distortion max(||F_b F_a^-1||, ||F_a F_b^-1||) of tensor pairs.

    ``||F_b F_a^-1||_2^2`` is the largest generalised eigenvalue of ``M_b v = lam M_a v``, the
    other norm squared one over the smallest.
    """
    lo, hi = _generalised_eigenvalues(Ma, Mb)
    return np.sqrt(np.maximum(hi, 1.0 / lo))


#: relative rounding allowance of the transformed coordinates of :class:`SiteIndex` (a few
#: ulps of the offset from the bucket's centre, times the norm of the transform)
_ROUNDING = 8 * np.finfo(float).eps


#: a bucket of sites is split by the anisotropy and direction of its tensors when it has at
#: least twice this many sites and its bound tensor makes the search look at more than
#: ``SPLIT_EXCESS`` times the ideal area; split parts below this size are searched together
MIN_BUCKET = 256
SPLIT_EXCESS = 4.0


def _shape_keys(M: np.ndarray) -> np.ndarray:
    """Key per tensor: ``floor(log2 lam_max / lam_min)`` and the direction of the fine axis in
    bins about ``1 / sqrt(ratio)`` wide, within which stretched tensors bound each other
    within a small factor."""
    a, b, c = M[:, 0, 0], M[:, 0, 1], M[:, 1, 1]
    lam_min = _lam_min(M)
    ratio_level = np.maximum(np.floor(np.log2((a + c - lam_min) / lam_min)), 0.0)
    bins = np.where(ratio_level < 2, 1.0, np.ceil(0.5 * np.pi * np.exp2(0.5 * ratio_level)))
    theta = np.mod(0.5 * np.arctan2(2.0 * b, a - c), np.pi)
    angle_bin = np.minimum(np.floor(theta / np.pi * bins), bins - 1)
    return np.column_stack([ratio_level, angle_bin]).astype(np.int64)


#: a split bucket's parts are also cut by a grid of this many cells across its extent, so
#: that one part does not hold distant sites of alike tensors (opposite sides of a ring)
SPLIT_CELLS = 4


def _cells(P: np.ndarray) -> np.ndarray:
    """Grid cell (column, row) of each point on ``SPLIT_CELLS`` cells across the points' extent."""
    lo = P.min(axis=0)
    side = float((P.max(axis=0) - lo).max()) / SPLIT_CELLS
    if not side > 0:
        return np.zeros((len(P), 2), dtype=np.int64)
    return np.minimum(np.floor((P - lo) / side), SPLIT_CELLS - 1).astype(np.int64)


def _groups(keys: np.ndarray) -> List[np.ndarray]:
    """Indices grouped by equal key rows (groups in key order, indices increasing)."""
    _, group = np.unique(keys.reshape(len(keys), -1), axis=0, return_inverse=True)
    group = group.reshape(-1)
    order = np.argsort(group, kind="stable")
    return np.split(order, np.flatnonzero(np.diff(group[order])) + 1)


@dataclass
class _Bucket:
    """Sites searched in the coordinates ``X = (P - centre) G``, where ``G^T G = B`` and
    ``B <= M_w`` (Loewner order) for every site w of the bucket."""

    ids: np.ndarray
    centre: np.ndarray
    G: np.ndarray
    tree: cKDTree
    lo: np.ndarray          # bounding box of the transformed sites
    hi: np.ndarray
    slack: float            # rounding allowance per unit of |offset from the centre|
    reach: float            # largest |P - centre| of the bucket
    sigma_min: float        # sqrt(lam_min(B)): |G v| >= sigma_min |v|


class SiteIndex:
    """Exact anisotropic proximity queries over sites that each measure in their own metric.

    ``candidates(Q, r2)`` returns every (query, site) pair with ``d_site(q)^2 < r2[query]``
    and ``nearest(Q)`` the site minimising ``d_site(q)``; both equal brute force over all
    sites.  Each bucket of sites has a tensor B with ``M_w >= B`` for all its sites, so
    ``d_w(q)^2 >= (q - w)^T B (q - w) = |G (q - w)|^2``: a KD-tree over ``G (w - centre)``
    queried with radius ``sqrt(r2)`` (plus a rounding allowance) misses no closer site.
    B is the better (larger determinant) of ``min lam_min I`` and ``c T``, T the mean of the
    bucket's tensors and c their smallest generalised eigenvalue against T.

    Buckets: sites with ``floor(log2 lam_min)`` equal; one whose B searches more than
    ``SPLIT_EXCESS`` times the area its sites' own tensors would (median over its sites:
    stretched tensors that turn) is split by anisotropy and direction (:func:`_shape_keys`)
    and by place (:func:`_cells`).
    Under a 300:1 constant metric the Euclidean radius ``r / sqrt(lam_min)`` alone looked at
    about 300 sites per query, B at a handful.  Queries are sent only to the buckets whose
    transformed bounding box they can reach.
    """

    def __init__(self, points: np.ndarray, metrics: np.ndarray):
        self.P = np.asarray(points, dtype=float)
        self.M = np.asarray(metrics, dtype=float)
        lam_min = _lam_min(self.M)
        self.buckets: List[_Bucket] = []
        for ids in _groups(np.floor(np.log2(lam_min))):
            B, excess = self._bound(ids, lam_min)
            if len(ids) < 2 * MIN_BUCKET or excess <= SPLIT_EXCESS:
                self.buckets.append(self._bucket(ids, B))
                continue
            parts = _groups(np.column_stack([_shape_keys(self.M[ids]), _cells(self.P[ids])]))
            rest = np.sort(np.concatenate([ids[k] for k in parts if len(k) < MIN_BUCKET] + [ids[:0]]))
            for k in parts:
                if len(k) >= MIN_BUCKET:
                    self.buckets.append(self._bucket(ids[k], self._bound(ids[k], lam_min)[0]))
            if len(rest):
                self.buckets.append(self._bucket(rest, self._bound(rest, lam_min)[0]))

    def _bound(self, ids: np.ndarray, lam_min: np.ndarray) -> Tuple[np.ndarray, float]:
        """The bucket tensor B of sites ``ids`` and its search-area excess (median over the
        sites of ``sqrt(det M_w / det B)``)."""
        Mb = self.M[ids]
        T = Mb.mean(axis=0)
        scale = float(np.abs(T).max())                      # scale-free generalised eigenvalues
        c = float(_generalised_eigenvalues(T / scale, Mb / scale)[0].min()) * (1.0 - 1e-9)
        iso = float(lam_min[ids].min()) * (1.0 - 1e-9)
        B = c * T if c * c * (T[0, 0] * T[1, 1] - T[0, 1] ** 2) > iso * iso else iso * np.eye(2)
        scale = float(np.abs(B).max())
        lo, hi = _generalised_eigenvalues(B / scale, Mb / scale)
        return B, float(np.median(np.sqrt(lo * hi)))

    def _bucket(self, ids: np.ndarray, B: np.ndarray) -> _Bucket:
        G = _sqrt_spd(B)
        centre = self.P[ids].mean(axis=0)
        off = self.P[ids] - centre
        X = off @ G
        return _Bucket(ids, centre, G, cKDTree(X), X.min(axis=0), X.max(axis=0),
                       _ROUNDING * float(np.linalg.norm(G, 2)), float(np.hypot(*off.T).max()),
                       float(np.sqrt(_lam_min(B))))

    def candidates(self, Q: np.ndarray, r2: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All (query index, site index, d2) with d2 = d_site(q)^2 < r2[query].

        Queries go in chunks of similar r2 (sorted); a KD-tree over a chunk's queries gives
        each bucket the queries within ``reach + r_max / sqrt(lam_min(B))`` of its centre
        (Euclidean: ``|G v| >= sqrt(lam_min(B)) |v|``), which its transformed bounding box
        then filters exactly, so a bucket costs in proportion to the queries near it.
        """
        Q = np.asarray(Q, dtype=float).reshape(-1, 2)
        r2 = np.broadcast_to(np.asarray(r2, dtype=float), (len(Q),))
        valid = np.flatnonzero(np.isfinite(r2) & (r2 > 0) & np.all(np.isfinite(Q), axis=1))
        valid = valid[np.argsort(r2[valid], kind="stable")]
        out_q, out_s, out_d = [], [], []
        for start in range(0, len(valid), QUERY_CHUNK):
            qc = valid[start:start + QUERY_CHUNK]
            Qc, rc = Q[qc], r2[qc]
            rad_max = math.sqrt(float(rc.max())) * (1 + 1e-9)
            qtree = cKDTree(Qc)
            for b in self.buckets:
                far = (b.reach + rad_max / b.sigma_min) * (1 + 1e-6)
                k = np.asarray(qtree.query_ball_point(b.centre, far), dtype=np.int64)
                if not len(k):
                    continue
                off = Qc[k] - b.centre
                Y = off @ b.G
                rad = np.sqrt(rc[k]) * (1 + 1e-9) + b.slack * (b.reach + np.hypot(*off.T))
                gap = np.maximum(np.maximum(b.lo - Y, Y - b.hi), 0.0)
                near = np.flatnonzero(np.einsum("ki,ki->k", gap, gap) <= rad * rad)
                if len(near):                 # counts first: lists only for queries with hits
                    near = near[b.tree.query_ball_point(Y[near], rad[near], return_length=True) > 0]
                if not len(near):
                    continue
                hits = b.tree.query_ball_point(Y[near], rad[near])
                lens = np.fromiter((len(h) for h in hits), dtype=np.int64, count=len(hits))
                total = int(lens.sum())
                qi = np.repeat(qc[k[near]], lens)
                si = b.ids[np.fromiter(itertools.chain.from_iterable(hits), dtype=np.int64, count=total)]
                d2 = _d2(Q[qi], self.P[si], self.M[si])
                keep = d2 < r2[qi]
                out_q.append(qi[keep])
                out_s.append(si[keep])
                out_d.append(d2[keep])
        if not out_q:
            z = np.zeros(0, dtype=np.int64)
            return z, z.copy(), np.zeros(0)
        return np.concatenate(out_q), np.concatenate(out_s), np.concatenate(out_d)

    def nearest(self, Q: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """(site index, d2) of the site nearest to each query in its own metric."""
        Q = np.asarray(Q, dtype=float).reshape(-1, 2)
        ub = np.full(len(Q), np.inf)
        for b in self.buckets:                  # an upper bound: the nearest in B's coordinates
            _, j = b.tree.query((Q - b.centre) @ b.G, k=1)
            ub = np.minimum(ub, _d2(Q, self.P[b.ids[j]], self.M[b.ids[j]]))
        qi, si, d2 = self.candidates(Q, ub * (1 + 1e-12) + 1e-300)
        order = np.lexsort((si, d2, qi))
        qi, si, d2 = qi[order], si[order], d2[order]
        first = np.ones(len(qi), dtype=bool)
        first[1:] = qi[1:] != qi[:-1]
        best_s = np.full(len(Q), -1, dtype=np.int64)
        best_d = np.full(len(Q), np.inf)
        best_s[qi[first]] = si[first]
        best_d[qi[first]] = d2[first]
        return best_s, best_d

    def closer_than(self, Q: np.ndarray, r2: np.ndarray, owners: np.ndarray) -> np.ndarray:
        """For each query, a site not in ``owners[query]`` with d^2 < r2 (1 - TIE)^2, else -1."""
        owners = np.asarray(owners, dtype=np.int64).reshape(len(Q), -1)
        qi, si, _ = self.candidates(Q, np.asarray(r2) * (1 - TIE) ** 2)
        foreign = ~np.any(si[:, None] == owners[qi], axis=1)
        out = np.full(len(Q), -1, dtype=np.int64)
        out[qi[foreign][::-1]] = si[foreign][::-1]
        return out


# --------------------------------------------------------------------------- the checks

class _Verifier:
    """State shared by the checks of one :func:`verify` call."""

    def __init__(self, mesh, domain, metric, min_angle: float, report: Report):
        self.mesh, self.domain, self.metric = mesh, domain, metric
        self.min_angle = float(min_angle)
        self.report = report
        self.size = float(domain.size)
        self.P = np.asarray(mesh.points, dtype=float)
        self.T = np.asarray(mesh.triangles)
        self.E = np.asarray(mesh.edges)
        self.EC = np.asarray(mesh.edge_curve)
        self.EP = np.asarray(mesh.edge_params, dtype=float)
        self.M: Optional[np.ndarray] = None
        self.index: Optional[SiteIndex] = None
        self.vor_q: Optional[np.ndarray] = None       # (T, 2) Voronoi vertex of each triangle
        self.vor_ok: Optional[np.ndarray] = None

    # ----------------------------------------------------------------- input
    def check_input(self) -> bool:
        """Shapes, index ranges, finiteness, metric SPD; False stops the other checks."""
        rep, P, T = self.report, self.P, self.T
        n = len(P)
        if P.ndim != 2 or P.shape[1] != 2 or not np.all(np.isfinite(P)):
            rep.add("input.mesh", "points must be a finite (N, 2) array")
            return False
        if T.ndim != 2 or T.shape[1] != 3 or not np.issubdtype(T.dtype, np.integer) or len(T) == 0:
            rep.add("input.mesh", "triangles must be a non-empty (M, 3) integer array")
            return False
        if T.min() < 0 or T.max() >= n:
            rep.add("input.mesh", f"triangle indices out of range [0, {n})")
            return False
        self.T = T.astype(np.int64)
        E = self.E
        if E.size and (E.ndim != 2 or E.shape[1] != 2 or self.EP.shape != E.shape
                       or self.EC.shape != (len(E),) or E.min() < 0 or E.max() >= n):
            rep.add("input.mesh", "curve edges, edge_curve and edge_params must be (E, 2), (E,), (E, 2) "
                                  "with node indices in range")
            return False
        self.E = E.reshape(-1, 2).astype(np.int64)
        self.EC = self.EC.reshape(-1).astype(np.int64)
        self.EP = self.EP.reshape(-1, 2)
        if len(self.EC) and (self.EC.min() < 0 or self.EC.max() >= len(self.domain.curves)):
            rep.add("input.mesh", "edge_curve refers to a curve the domain does not have")
            return False
        try:
            M = np.asarray(self.metric(P), dtype=float).reshape(n, 2, 2)
        except Exception as exc:                                         # noqa: BLE001
            rep.add("input.metric", f"the metric failed on the mesh points: {exc}")
            return False
        bad = ~np.all(np.isfinite(M), axis=(1, 2))
        with np.errstate(invalid="ignore"):
            bad |= ~(np.abs(M[:, 0, 1] - M[:, 1, 0]) <= 1e-9 * np.abs(M).max(axis=(1, 2)))
            bad |= ~(_lam_min(0.5 * (M + np.swapaxes(M, 1, 2))) > 0)
        if bad.any():
            rep.add_many("input.metric", bad, lambda i: f"metric not SPD at node {i}",
                         lambda i: P[i], lambda i: (i,))
            return False
        self.M = 0.5 * (M + np.swapaxes(M, 1, 2))
        return True

    def build_index(self) -> bool:
        self.index = SiteIndex(self.P, self.M)
        return True

    # ----------------------------------------------------------------- 1. triangulation
    def check_triangulation(self) -> None:
        rep, P, T = self.report, self.P, self.T
        n = len(P)
        a, b, c = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]
        area = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
        cen = (a + b + c) / 3.0
        tiny = 1e-14 * self.size ** 2
        rep.add_many("triangulation.orientation", area < -tiny,
                     lambda i: f"triangle {i} is clockwise (area {area[i]:.3g})", lambda i: cen[i],
                     lambda i: (i,))
        rep.add_many("triangulation.degenerate", np.abs(area) <= tiny,
                     lambda i: f"triangle {i} is degenerate (area {area[i]:.3g})", lambda i: cen[i],
                     lambda i: (i,))
        # duplicate triangles and repeated vertices
        srt = np.sort(T, axis=1)
        rep.add_many("triangulation.degenerate", (srt[:, 0] == srt[:, 1]) | (srt[:, 1] == srt[:, 2]),
                     lambda i: f"triangle {i} repeats a vertex", lambda i: cen[i], lambda i: (i,))
        _, first = np.unique(srt, axis=0, return_index=True)
        dup = np.ones(len(T), dtype=bool)
        dup[first] = False
        rep.add_many("triangulation.duplicate", dup, lambda i: f"triangle {i} duplicates another one",
                     lambda i: cen[i], lambda i: (i,))
        # edges
        he = T[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)                      # half-edge h: tri h // 3
        key = np.minimum(he[:, 0], he[:, 1]) * n + np.maximum(he[:, 0], he[:, 1])
        order = np.argsort(key, kind="stable")
        uniq, start, count = np.unique(key[order], return_index=True, return_counts=True)
        self.edge_key = uniq
        self.edge_nodes = np.column_stack([uniq // n, uniq % n])
        self.edge_count = count
        self.edge_tri = np.full((len(uniq), 2), -1, dtype=np.int64)
        self.edge_tri[:, 0] = order[start] // 3
        two = count >= 2
        self.edge_tri[two, 1] = order[start[two] + 1] // 3
        mid = 0.5 * (P[self.edge_nodes[:, 0]] + P[self.edge_nodes[:, 1]])
        rep.add_many("triangulation.manifold", count > 2,
                     lambda i: f"edge {_tup(self.edge_nodes[i])} is in {count[i]} triangles",
                     lambda i: mid[i], lambda i: tuple(self.edge_nodes[i]))
        h0, h1 = order[start[two]], order[start[two] + 1]
        same = np.zeros(len(uniq), dtype=bool)
        same[two] = he[h0, 0] == he[h1, 0]
        rep.add_many("triangulation.manifold", same & ~(count > 2),
                     lambda i: f"edge {_tup(self.edge_nodes[i])} has the same orientation in both "
                               f"triangles {_tup(self.edge_tri[i])} (overlap or flipped triangle)",
                     lambda i: mid[i], lambda i: tuple(self.edge_tri[i]))
        # boundary edges must be curve edges
        self.curve_key = np.minimum(self.E[:, 0], self.E[:, 1]) * n + np.maximum(self.E[:, 0], self.E[:, 1])
        boundary = count == 1
        on_curve = np.isin(uniq, self.curve_key)
        rep.add_many("triangulation.boundary", boundary & ~on_curve,
                     lambda i: f"boundary edge {_tup(self.edge_nodes[i])} of the triangulation is not a "
                               "curve edge (hole or gap)", lambda i: mid[i], lambda i: tuple(self.edge_nodes[i]))
        # points
        used = np.zeros(n, dtype=bool)
        used[T.ravel()] = True
        rep.add_many("triangulation.points", ~used, lambda i: f"point {i} is in no triangle",
                     lambda i: P[i], lambda i: (i,))
        pairs = cKDTree(P).query_pairs(1e-12 * self.size, output_type="ndarray")
        rep.add_many("triangulation.points", np.ones(len(pairs), dtype=bool),
                     lambda i: f"points {_tup(pairs[i])} coincide", lambda i: P[pairs[i][0]],
                     lambda i: tuple(pairs[i]))
        # area, total and per region: every curve edge's chord error counts for the regions on
        # its sides (an interior curve bounds two regions), the boundary ones for the total
        chord = self._chord_areas(on_curve)
        on_boundary = np.isin(self.curve_key, self.edge_key[boundary & on_curve])
        self._check_areas(area, chord, on_boundary)

    def _chord_areas(self, curve_edge: np.ndarray) -> np.ndarray:
        """Area between each curve edge and its chord (sampled polygon), per curve edge, for
        the triangulation edges selected by ``curve_edge``."""
        out = np.zeros(len(self.E))
        sel = np.isin(self.curve_key, self.edge_key[curve_edge])
        s = (np.arange(1, CURVE_SAMPLES + 1) / (CURVE_SAMPLES + 1))
        for c in np.unique(self.EC[sel]):
            k = np.flatnonzero(sel & (self.EC == c))
            t = self.EP[k, :1] + (self.EP[k, 1:] - self.EP[k, :1]) * s
            z = np.asarray(self.domain.curves[int(c)].point(t.ravel()), dtype=float).reshape(len(k), -1, 2)
            poly = np.concatenate([self.P[self.E[k, 0]][:, None], z, self.P[self.E[k, 1]][:, None]], axis=1)
            x, y = poly[..., 0], poly[..., 1]
            out[k] = 0.5 * np.abs(np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1))
        return out

    def _check_areas(self, area: np.ndarray, chord: np.ndarray, on_boundary: np.ndarray) -> None:
        rep, d = self.report, self.domain
        total = float(area.sum())
        tol = 1.5 * float(chord[on_boundary].sum()) + 1e-9 * abs(float(d.area)) + 1e-12 * self.size ** 2
        self.report.figures["area"] = total
        self.report.figures["area_domain"] = float(d.area)
        if not abs(total - float(d.area)) <= tol:
            rep.add("triangulation.area", f"triangles cover {total:.12g}, the domain has {float(d.area):.12g} "
                                          f"(tolerance {tol:.3g} from the chord error)")
        R = len(d.regions)
        regions = np.asarray(self.mesh.regions).reshape(-1)
        if regions.shape != (len(self.T),) or (len(regions) and (regions.min() < 0 or regions.max() >= R)):
            rep.add("triangulation.regions", f"regions must give each triangle an id in [0, {R})")
            return
        region_area = np.asarray(getattr(d, "region_area", [r.area for r in d.regions]), dtype=float)
        got = np.bincount(regions, weights=area, minlength=R)
        # chord error of the curve edges bounding each region (either side: a generous bound)
        reg_tol = np.full(R, 1e-9 * abs(float(d.area)) + 1e-12 * self.size ** 2)
        if len(self.E):
            ek = np.searchsorted(self.edge_key, self.curve_key)
            ek = np.clip(ek, 0, len(self.edge_key) - 1)
            found = self.edge_key[ek] == self.curve_key
            for side in (0, 1):
                t = self.edge_tri[ek, side]
                has = found & (t >= 0)
                np.add.at(reg_tol, regions[t[has]], 1.5 * chord[has])
        rep.add_many("triangulation.regions", ~(np.abs(got - region_area) <= reg_tol),
                     lambda i: f"region {i}: triangles cover {got[i]:.12g}, the region has {region_area[i]:.12g}",
                     lambda i: None, lambda i: (i,))

    # ----------------------------------------------------------------- 2. curves
    def check_curves(self) -> None:
        rep, d, P = self.report, self.domain, self.P
        tol = 1e-9 * self.size
        E, EC, EP = self.E, self.EC, self.EP
        # nodes on the exact curves
        worst = 0.0
        for c in np.unique(EC):
            k = np.flatnonzero(EC == c)
            z = np.asarray(d.curves[int(c)].point(EP[k].ravel()), dtype=float).reshape(-1, 2, 2)
            dist = np.hypot(*(P[E[k]] - z).transpose(2, 0, 1))            # (len(k), 2)
            worst = max(worst, float(dist.max()))
            bad = np.any(dist > tol, axis=1)
            rep.add_many("curves.on_curve", bad,
                         lambda i: f"curve edge {k[i]} of curve {c}: node off the curve by "
                                   f"{dist[i].max():.3g} (tolerance {tol:.3g})",
                         lambda i: P[E[k[i], int(np.argmax(dist[i]))]], lambda i: tuple(E[k[i]]))
        rep.figures["curve_node_max_distance"] = worst
        # curve edges are triangulation edges
        missing = ~np.isin(self.curve_key, self.edge_key)
        rep.add_many("curves.edge", missing, lambda i: f"curve edge {_tup(E[i])} (curve {EC[i]}) is not an "
                                                       "edge of the triangulation",
                     lambda i: 0.5 * (P[E[i, 0]] + P[E[i, 1]]), lambda i: tuple(E[i]))
        self._check_chains()
        self._check_vertices()

    def _curve_range(self, c: int) -> Tuple[float, float]:
        d = self.domain
        sel = np.asarray(d.piece_curve) == c
        if sel.any():
            pt = np.asarray(d.piece_t, dtype=float)[sel]
            return float(pt.min()), float(pt.max())
        curve = d.curves[c]
        return float(curve.t0), float(curve.t1)

    def _check_chains(self) -> None:
        rep, E, EC, EP, P = self.report, self.E, self.EC, self.EP, self.P
        for c in range(len(self.domain.curves)):
            k = np.flatnonzero(EC == c)
            lo, hi = self._curve_range(c)
            ptol = 1e-9 * max(1.0, abs(lo), abs(hi), hi - lo)
            if not len(k):
                rep.add("curves.chain", f"curve {c} has no mesh edges", None, (c,))
                continue
            k = k[np.argsort(EP[k, 0], kind="stable")]
            p, e = EP[k], E[k]
            bad = ~(p[:, 1] > p[:, 0])
            rep.add_many("curves.chain", bad, lambda i: f"curve {c}: edge {k[i]} has parameters "
                                                        f"{p[i, 0]:.12g} -> {p[i, 1]:.12g} (not increasing)",
                         lambda i: P[e[i, 0]], lambda i: tuple(e[i]))
            gap = ~(np.abs(p[1:, 0] - p[:-1, 1]) <= ptol) | (e[1:, 0] != e[:-1, 1])
            rep.add_many("curves.chain", gap, lambda i: f"curve {c}: edges {k[i]} and {k[i + 1]} do not join "
                                                        f"(t {p[i, 1]:.12g} / {p[i + 1, 0]:.12g}, nodes "
                                                        f"{e[i, 1]} / {e[i + 1, 0]})",
                         lambda i: P[e[i, 1]], lambda i: (e[i, 1], e[i + 1, 0]))
            if not (abs(p[0, 0] - lo) <= ptol and abs(p[-1, 1] - hi) <= ptol):
                rep.add("curves.chain", f"curve {c}: edges cover t in [{p[0, 0]:.12g}, {p[-1, 1]:.12g}], "
                                        f"the curve is [{lo:.12g}, {hi:.12g}]", P[e[0, 0]], (c,))

    def _check_vertices(self) -> None:
        """Every domain vertex is a mesh node, and the node at its pieces' end parameters."""
        rep, d, P = self.report, self.domain, self.P
        V = np.asarray(d.vertices, dtype=float).reshape(-1, 2)
        tol = 1e-9 * self.size
        dist, node = cKDTree(P).query(V, k=1)
        missing = dist > tol
        rep.add_many("curves.vertex", missing, lambda i: f"domain vertex {i} is not a mesh node "
                                                         f"(nearest node {dist[i]:.3g} away)",
                     lambda i: V[i], lambda i: (i,))
        self.vertex_node = np.where(missing, -1, node)
        # the chain of each curve passes through the vertex nodes at the pieces' ends
        E, EC, EP = self.E, self.EC, self.EP
        for k, (c, (ta, tb), (va, vb)) in enumerate(zip(np.asarray(d.piece_curve),
                                                        np.asarray(d.piece_t, dtype=float),
                                                        np.asarray(d.piece_vertices))):
            sel = np.flatnonzero(EC == c)
            if not len(sel):
                continue
            params = np.concatenate([EP[sel, 0], EP[sel, 1]])
            nodes = np.concatenate([E[sel, 0], E[sel, 1]])
            ptol = 1e-9 * max(1.0, abs(ta), abs(tb), tb - ta)
            for t, v in ((ta, va), (tb, vb)):
                at = np.flatnonzero(np.abs(params - t) <= ptol)
                if not len(at) or (self.vertex_node[v] >= 0 and not np.all(nodes[at] == self.vertex_node[v])):
                    rep.add("curves.vertex", f"piece {k} of curve {c}: no mesh node of domain vertex {v} at "
                                             f"t = {t:.12g}", V[v], (v,))

    def check_encroachment(self) -> None:
        """Samples inside each curve edge: nearest site must be one of the edge's endpoints."""
        rep, E, EC, EP, P, M = self.report, self.E, self.EC, self.EP, self.P, self.M
        if not len(E):
            return
        s = np.arange(1, CURVE_SAMPLES + 1) / (CURVE_SAMPLES + 1)
        Z = np.zeros((len(E), CURVE_SAMPLES, 2))
        for c in np.unique(EC):
            k = np.flatnonzero(EC == c)
            t = EP[k, :1] + (EP[k, 1:] - EP[k, :1]) * s
            Z[k] = np.asarray(self.domain.curves[int(c)].point(t.ravel()), dtype=float).reshape(len(k), -1, 2)
        owner = np.repeat(E, CURVE_SAMPLES, axis=0)
        z = Z.reshape(-1, 2)
        r2 = np.minimum(_d2(z, P[owner[:, 0]], M[owner[:, 0]]), _d2(z, P[owner[:, 1]], M[owner[:, 1]]))
        w = self.index.closer_than(z, r2, owner).reshape(len(E), CURVE_SAMPLES)
        hit = np.any(w >= 0, axis=1)
        j = np.argmax(w >= 0, axis=1)
        rep.add_many("curves.encroached", hit,
                     lambda i: f"curve edge {_tup(E[i])} (curve {EC[i]}) is encroached by node {w[i, j[i]]}",
                     lambda i: Z[i, j[i]], lambda i: (E[i, 0], E[i, 1], w[i, j[i]]))

    # ----------------------------------------------------------------- 3. Delaunay
    def check_delaunay(self) -> None:
        rep, P, T, M = self.report, self.P, self.T, self.M
        nt = len(T)
        q = np.full((nt, 2), np.nan)
        r2 = np.full(nt, np.nan)
        ok = np.zeros(nt, dtype=bool)
        for start in range(0, nt, ROOT_CHUNK):
            tc = T[start:start + ROOT_CHUNK]
            Pc, Mc = P[tc], M[tc]
            # cheap first try (Newton from the averaged circumcentre), then all roots
            first = voronoi_vertex_newton_batch(Pc, Mc)
            todo = np.arange(len(tc))
            todo = self._accept_roots(todo, first, tc, start, q, r2, ok)
            if len(todo):
                roots = voronoi_vertices_all_roots_batch(Pc[todo], Mc[todo])    # (k, 4, 2)
                pos = np.full(len(tc), -1, dtype=np.int64)
                pos[todo] = np.arange(len(todo))
                for j in range(roots.shape[1]):
                    if not len(todo):
                        break
                    cand = np.full((len(tc), 2), np.nan)
                    cand[todo] = roots[pos[todo], j]
                    todo = self._accept_roots(todo, cand, tc, start, q, r2, ok)
        cen = P[T].mean(axis=1)
        rep.add_many("delaunay.vertex", ~ok,
                     lambda i: f"triangle {i} {_tup(T[i])} has no Voronoi vertex whose nearest sites are its "
                               "vertices (not anisotropic Delaunay)", lambda i: cen[i], lambda i: (i,))
        self.vor_q, self.vor_ok = q, ok
        self._check_vertex_wedges()
        self._check_arc_wedges()

    def _accept_roots(self, todo: np.ndarray, cand: np.ndarray, tc: np.ndarray, start: int,
                      q: np.ndarray, r2: np.ndarray, ok: np.ndarray) -> np.ndarray:
        """Accept cand[todo] where no other site is closer; return the triangles still open."""
        P, M = self.P, self.M
        c = cand[todo]
        has = np.all(np.isfinite(c), axis=1)
        sel, c = todo[has], c[has]
        if not len(sel):
            return todo
        own = tc[sel]
        rr = np.mean([_d2(c, P[own[:, i]], M[own[:, i]]) for i in range(3)], axis=0)
        good = self.index.closer_than(c, rr, own) < 0
        g = sel[good] + start
        q[g], r2[g], ok[g] = c[good], rr[good], True
        done = np.zeros(len(tc), dtype=bool)
        done[sel[good]] = True
        return todo[~done[todo]]

    def _wedge_cos(self, q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """cos of the angle at a between q and b in M_a, for node index arrays a, b."""
        P, M = self.P, self.M
        u, v = q - P[a], P[b] - P[a]
        Mv = np.einsum("kij,kj->ki", M[a], v)
        num = np.einsum("ki,ki->k", u, Mv)
        den = np.sqrt(np.maximum(_d2(q, P[a], M[a]) * np.einsum("ki,ki->k", v, Mv), 1e-300))
        return num / den

    def _check_vertex_wedges(self) -> None:
        T, q, ok = self.T, self.vor_q, self.vor_ok
        idx = np.flatnonzero(ok)
        bad = np.zeros(len(T), dtype=bool)
        for i, j in ((0, 1), (1, 2), (2, 0)):
            a, b = T[idx, i], T[idx, j]
            bad[idx] |= (self._wedge_cos(q[idx], a, b) < -TIE) | (self._wedge_cos(q[idx], b, a) < -TIE)
        self.report.add_many("delaunay.wedge", bad,
                             lambda i: f"Voronoi vertex of triangle {i} {_tup(T[i])} is not wedged",
                             lambda i: q[i], lambda i: (i,))

    def _bisector_on_curve(self, k: np.ndarray) -> np.ndarray:
        """Points of curve edges k where d_a = d_b (bisection on the exact curve)."""
        P, M, E, EC, EP = self.P, self.M, self.E, self.EC, self.EP
        out = np.full((len(k), 2), np.nan)
        for c in np.unique(EC[k]):
            sel = np.flatnonzero(EC[k] == c)
            kk = k[sel]
            a, b = E[kk, 0], E[kk, 1]
            lo, hi = EP[kk, 0].copy(), EP[kk, 1].copy()
            curve = self.domain.curves[int(c)]
            for _ in range(52):
                mid = 0.5 * (lo + hi)
                z = np.asarray(curve.point(mid), dtype=float).reshape(-1, 2)
                g = _d2(z, P[a], M[a]) - _d2(z, P[b], M[b])
                neg = g < 0
                lo, hi = np.where(neg, mid, lo), np.where(neg, hi, mid)
            out[sel] = np.asarray(curve.point(0.5 * (lo + hi)), dtype=float).reshape(-1, 2)
        return out

    def _check_arc_wedges(self) -> None:
        """Where a wedge boundary line of (a, b) meets the bisector between the arc's ends."""
        rep, P, M, q, ok = self.report, self.P, self.M, self.vor_q, self.vor_ok
        en, et = self.edge_nodes, self.edge_tri
        t0ok = ok[et[:, 0]]
        interior = (self.edge_count == 2) & t0ok & ok[np.maximum(et[:, 1], 0)]
        boundary = (self.edge_count == 1) & t0ok & np.isin(self.edge_key, self.curve_key)
        end1 = q[et[:, 0]].copy()
        end2 = np.full_like(end1, np.nan)
        end2[interior] = q[et[interior, 1]]
        bidx = np.flatnonzero(boundary)
        if len(bidx):
            ck = np.searchsorted(np.sort(self.curve_key), self.edge_key[bidx])
            corder = np.argsort(self.curve_key, kind="stable")
            end2[bidx] = self._bisector_on_curve(corder[ck])
        sel = np.flatnonzero(interior | boundary)
        if not len(sel):
            return
        a, b = en[sel, 0], en[sel, 1]
        pa, pb, Ma, Mb = P[a], P[b], M[a], M[b]
        pts = []
        for o, g in ((pa, np.einsum("kij,kj->ki", Ma, pb - pa)), (pb, np.einsum("kij,kj->ki", Mb, pa - pb))):
            n = np.stack([-g[:, 1], g[:, 0]], axis=1)                    # along the wedge boundary
            da, db = o - pa, o - pb
            A = _d2(n, 0.0, Ma) - _d2(n, 0.0, Mb)
            B = np.einsum("ki,kij,kj->k", n, Ma, da) - np.einsum("ki,kij,kj->k", n, Mb, db)
            C = _d2(da, 0.0, Ma) - _d2(db, 0.0, Mb)
            disc = B * B - A * C
            with np.errstate(invalid="ignore", divide="ignore"):
                sq = np.sqrt(disc)
                qq = -(B + np.where(B < 0, -sq, sq))
                for s in (qq / A, C / qq):
                    s = np.where(disc >= 0, s, np.nan)
                    pts.append(o + s[:, None] * n)
        Z = np.stack(pts, axis=1)                                          # (k, 4, 2)
        e1, e2 = end1[sel], end2[sel]
        chord = e2 - e1
        L2 = np.einsum("ki,ki->k", chord, chord)
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.einsum("kmi,ki->km", Z - e1[:, None], chord) / L2[:, None]
            between = np.all(np.isfinite(Z), axis=2) & (t > 1e-6) & (t < 1 - 1e-6)
        ki, mi = np.nonzero(between)
        bad = np.zeros(len(en), dtype=bool)
        where = np.full((len(en), 2), np.nan)
        if len(ki):
            z = Z[ki, mi]
            owners = np.column_stack([a[ki], b[ki]])
            r2 = _d2(z, P[a[ki]], Ma[ki])
            on_arc = self.index.closer_than(z, r2, owners) < 0
            bad[sel[ki[on_arc]]] = True
            where[sel[ki[on_arc]]] = z[on_arc]
        rep.add_many("delaunay.wedge", bad,
                     lambda i: f"Voronoi arc of edge {_tup(en[i])} leaves wedge({en[i][0]}, {en[i][1]})",
                     lambda i: where[i], lambda i: tuple(en[i]))

    # ----------------------------------------------------------------- 4. quality
    def _angles(self, metrics: np.ndarray) -> np.ndarray:
        """Angles (T, 3 metrics, 3 vertices) in degrees; metrics (T, K, 2, 2)."""
        X = self.P[self.T]                                                  # (T, 3, 2)
        u = np.roll(X, -1, axis=1) - X                                      # to the next vertex
        w = np.roll(X, 1, axis=1) - X                                       # to the previous one
        uMw = np.einsum("tvi,tkij,tvj->tkv", u, metrics, w)
        uMu = np.einsum("tvi,tkij,tvj->tkv", u, metrics, u)
        wMw = np.einsum("tvi,tkij,tvj->tkv", w, metrics, w)
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = uMw / np.sqrt(uMu * wMw)
        return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))

    def _small_angles(self) -> List[Tuple[int, int, int, float]]:
        """Small input angles: the domain's (Euclidean) plus those small in the apex metric.

        Each sector between consecutive pieces at a vertex, inside the domain, measured
        between the tangents mapped by the apex's F (an orientation-preserving linear map, so
        the sectors keep their order and side).
        """
        d = self.domain
        out = [tuple(s)[:4] for s in getattr(d, "small_angles", [])]
        pc, pt, pv = np.asarray(d.piece_curve), np.asarray(d.piece_t, dtype=float), np.asarray(d.piece_vertices)
        left, right = np.asarray(d.piece_left_region), np.asarray(d.piece_right_region)
        if not len(pc):
            return out
        V = np.asarray(d.vertices, dtype=float).reshape(-1, 2)
        verts = np.unique(pv)
        F = _sqrt_spd(np.asarray(self.metric(V[verts]), dtype=float).reshape(-1, 2, 2))
        Fof = {int(v): F[i] for i, v in enumerate(verts)}
        rays: Dict[int, List[Tuple[float, int, int]]] = {}
        for k in range(len(pc)):
            c = d.curves[int(pc[k])]
            ta, tb = pt[k]
            span = tb - ta
            for at_start, v, region in ((True, int(pv[k, 0]), int(left[k])), (False, int(pv[k, 1]), int(right[k]))):
                for frac in (0.0, 1e-9, 1e-6, 1e-3):          # step inside at a vanishing derivative
                    t = ta + frac * span if at_start else tb - frac * span
                    g = np.asarray(c.derivative(t), dtype=float) * (1.0 if at_start else -1.0)
                    if np.hypot(*g) > 0:
                        break
                g = Fof[v] @ g
                rays.setdefault(v, []).append((math.atan2(g[1], g[0]), k, region))
        seen = {(s[0], s[1], s[2]) for s in out}
        for v, fan in rays.items():
            if len(fan) < 2:
                continue
            fan.sort()
            for i, (th_a, ka, region) in enumerate(fan):
                th_b, kb, _ = fan[(i + 1) % len(fan)]
                ang = (th_b - th_a) % (2 * math.pi)
                if region >= 0 and ang < SMALL_INPUT_ANGLE and (v, ka, kb) not in seen:
                    out.append((v, ka, kb, ang))
        return out

    def check_quality(self) -> None:
        rep, T, M, P = self.report, self.T, self.M, self.P
        ang = self._angles(M[T])                                            # (T, 3, 3)
        poor_at = np.any(ang < self.min_angle - 1e-9, axis=1)               # (T, 3) by vertex
        small = self._small_angles()
        exempt_ok = np.zeros_like(poor_at)
        # the smallest input angle (radians, in the apex's metric) behind each exemption: an
        # exempt triangle may not go below the floor of Delaunay refinement with concentric
        # shells, asin((sqrt 3 / 2) sin(phi / 2)) (docs/design.md section 2)
        phi = np.full(len(T), np.inf)
        if small:
            d = self.domain
            vnode = getattr(self, "vertex_node", None)
            if vnode is None:
                vnode = cKDTree(P).query(np.asarray(d.vertices, dtype=float).reshape(-1, 2), k=1)[1]
            apex_phi: Dict[int, float] = {}
            for s in small:
                if vnode[s[0]] >= 0:
                    a = int(vnode[s[0]])
                    apex_phi[a] = min(apex_phi.get(a, np.inf), float(s[3]))
            apex = np.array(sorted(apex_phi), dtype=np.int64)
            exempt_ok |= np.isin(T, apex)
            for a, ang_a in apex_phi.items():
                at = (T == a).any(axis=1)
                phi[at] = np.minimum(phi[at], ang_a)
            pc = np.asarray(d.piece_curve)
            pair_phi: Dict[Tuple[int, int], float] = {}
            for s in small:
                key = _tup(sorted((int(pc[s[1]]), int(pc[s[2]]))))
                if key[0] != key[1]:
                    pair_phi[key] = min(pair_phi.get(key, np.inf), float(s[3]))
            n = len(P)
            for (c1, c2), ang_p in sorted(pair_phi.items()):
                on1 = np.zeros(n, dtype=bool)
                on2 = np.zeros(n, dtype=bool)
                on1[self.E[self.EC == c1].ravel()] = True
                on2[self.E[self.EC == c2].ravel()] = True
                for i in range(3):
                    x, y = T[:, (i + 1) % 3], T[:, (i + 2) % 3]
                    spans = (on1[x] & on2[y]) | (on2[x] & on1[y])
                    exempt_ok[:, i] |= spans
                    phi[spans] = np.minimum(phi[spans], ang_p)
        poor = poor_at.any(axis=1)
        exempt = poor & ~np.any(poor_at & ~exempt_ok, axis=1)
        fail = poor & ~exempt
        tmin = np.nanmin(ang, axis=(1, 2))
        cen = P[T].mean(axis=1)
        rep.add_many("quality.angle", fail,
                     lambda i: f"triangle {i} {_tup(T[i])}: angle {tmin[i]:.3f} deg < {self.min_angle} deg",
                     lambda i: cen[i], lambda i: (i,))
        floor = np.degrees(np.arcsin(0.5 * math.sqrt(3.0) * np.sin(0.5 * np.minimum(phi, np.pi))))
        below = exempt & (tmin < floor - 1e-9)
        rep.add_many("quality.floor", below,
                     lambda i: (f"exempt triangle {i} {_tup(T[i])}: angle {tmin[i]:.3f} deg below the "
                                f"small-corner floor {floor[i]:.3f} deg (input angle "
                                f"{math.degrees(phi[i]):.2f} deg)"),
                     lambda i: cen[i], lambda i: (i,))
        f = rep.figures
        f["exempt"] = int(exempt.sum())
        if exempt.any():
            f["exempt_angle_min"] = float(tmin[exempt].min())
            f["exempt_floor_margin"] = float((tmin - floor)[exempt].min())
        f["mesh_exempt"] = int(np.count_nonzero(np.asarray(self.mesh.exempt))) \
            if np.size(self.mesh.exempt) else 0
        f["small_input_angles"] = len(small)
        pick = tmin[~exempt]
        if len(pick):
            f["angle_min"] = float(pick.min())
            f["angle_p1"] = float(np.percentile(pick, 1))
            f["angle_mean"] = float(pick.mean())
        Mc = np.asarray(self.metric(cen), dtype=float).reshape(-1, 1, 2, 2)
        cang = np.nanmin(self._angles(Mc), axis=(1, 2))[~exempt]
        if len(cang):
            f["centroid_angle_min"] = float(cang.min())

    # ----------------------------------------------------------------- 5. figures
    def edge_figures(self) -> None:
        """Metric edge lengths (average of the endpoint tensors) and relative distortion."""
        P, M = self.P, self.M
        if not hasattr(self, "edge_nodes"):
            return
        a, b = self.edge_nodes[:, 0], self.edge_nodes[:, 1]
        v = P[b] - P[a]
        length = np.sqrt(_d2(v, 0.0, 0.5 * (M[a] + M[b])))
        f = self.report.figures
        f["edges"] = int(len(length))
        f["edge_length_mean"] = float(length.mean())
        f["edge_length_p5"] = float(np.percentile(length, 5))
        f["edge_length_p95"] = float(np.percentile(length, 95))
        f["edge_length_share"] = float(np.mean((length >= 1 / math.sqrt(2)) & (length <= math.sqrt(2))))
        f["tau_max"] = float(_tau(M[a], M[b]).max())


def verify(mesh, domain, metric, min_angle: float = 20.0, *, check_delaunay: bool = True) -> Report:
    """Check ``mesh`` against ``domain`` and ``metric`` (docs/design.md section 4); never raises.

    Parameters
    ----------
    mesh : :class:`anisomesh.mesh.Mesh`
    domain : :class:`anisomesh.Domain` the mesh was made for.
    metric : callable ``(N, 2) points -> (N, 2, 2)`` SPD tensors.
    min_angle : degrees; every angle measured in each vertex metric must reach it (except the
        small-input-angle exemptions).
    check_delaunay : run the anisotropic Delaunay and wedge checks (the costly part).

    Returns
    -------
    :class:`Report`; ``report.ok`` is True when every check passed.  Figures: ``triangles``,
    ``points``, ``angle_min``/``angle_p1``/``angle_mean`` (per triangle the smallest angle
    over its three vertex metrics, over non-exempt triangles, degrees),
    ``centroid_angle_min``, ``edge_length_mean/p5/p95/share`` (metric length
    ``sqrt(v^T M v)`` with M the mean of the two endpoint tensors; share in
    [1/sqrt 2, sqrt 2]), ``tau_max``, ``exempt``, ``time_<check>_s``, ``mesh_stats``.
    """
    report = Report()
    f = report.figures
    f["triangles"] = int(np.shape(mesh.triangles)[0]) if np.ndim(mesh.triangles) else 0
    f["points"] = int(np.shape(mesh.points)[0]) if np.ndim(mesh.points) else 0
    f["min_angle"] = float(min_angle)
    f["mesh_stats"] = _jsonable(dict(getattr(mesh, "stats", {}) or {}))
    v = _Verifier(mesh, domain, metric, min_angle, report)

    def run(name: str, fn: Callable[[], Any]) -> Any:
        t = time.perf_counter()
        try:
            return fn()
        except Exception as exc:                                            # noqa: BLE001
            report.add(f"{name}.error", f"the {name} check could not run: {type(exc).__name__}: {exc}")
            return False
        finally:
            f[f"time_{name}_s"] = time.perf_counter() - t

    if not run("input", v.check_input):
        return report
    run("triangulation", v.check_triangulation)
    run("curves", v.check_curves)
    if run("index", v.build_index):
        run("encroachment", v.check_encroachment)
        if check_delaunay:
            run("delaunay", v.check_delaunay)
    run("quality", v.check_quality)
    run("figures", v.edge_figures)
    return report
