"""Metric-unit optimisation of the seeds: ODT points, splits and collapses keep a valid
triangulation, move only free seeds, and make the edges more nearly unit."""
import math

import numpy as np
from scipy.spatial import Delaunay

from anisomesh import examples
from anisomesh import metric as am
from anisomesh.metric import graded
from anisomesh.voronoi import optimise as O
from anisomesh.voronoi.refine import RefineOptions, Refiner


def _ccw(P, tris):
    tris = tris.astype(np.int64).copy()
    a, b, c = P[tris[:, 0]], P[tris[:, 1]], P[tris[:, 2]]
    neg = ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])) < 0
    tris[neg] = tris[neg][:, [0, 2, 1]]
    return tris


def _assert_valid(P, T):
    """Positive orientation and every directed edge at most once (no fold, no overlap)."""
    a, b, c = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]
    assert (((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])) > 0).all()
    directed = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    assert len(np.unique(directed, axis=0)) == len(directed)
    # a triangulation of a disk: V - E + F = 1
    undirected = np.unique(np.sort(directed, axis=1), axis=0)
    assert len(np.unique(T)) - len(undirected) + len(T) == 1


def test_odt_points_are_affine_invariant_and_fix_a_regular_star():
    rng = np.random.default_rng(3)
    P = rng.random((60, 2))
    T = _ccw(P, Delaunay(P).simplices)
    ident = np.tile(np.eye(2), (len(P), 1, 1))
    A = np.array([[3.0, 1.0], [0.0, 0.5]])
    Ainv = np.linalg.inv(A)
    Mmapped = np.tile(Ainv.T @ Ainv, (len(P), 1, 1))      # lengths of A x in it = lengths of x
    z = O.odt_points(P, ident, T)
    zm = O.odt_points(P @ A.T, Mmapped, T)
    used = np.isfinite(z[:, 0])
    assert np.allclose(zm[used], z[used] @ A.T, atol=1e-9)
    # the centre of a regular hexagon is its own ODT point
    ang = np.arange(6) * math.pi / 3
    hexa = np.vstack([[0.0, 0.0], np.column_stack([np.cos(ang), np.sin(ang)])])
    H = np.array([[0, k, k % 6 + 1] for k in range(1, 7)])
    assert np.allclose(O.odt_points(hexa, np.tile(np.eye(2), (7, 1, 1)), H)[0], 0.0, atol=1e-12)


def _collapse(opt, s):
    x, y, _ = O._edges(s.T)
    return opt._collapse(s, x, y, O._lengths(s, x, y), np.zeros(len(s.T), dtype=bool))


def _star(d):
    """Seed 0, its shortest edge to fixed site 1, and the fixed link 1, a, b, c, d, e (ccw)."""
    P = np.array([[0.0, 0.0], [0.3, 0.0], [1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], d, [0.6, -1.0]])
    T = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5], [0, 5, 6], [0, 6, 1]])
    kind = np.array([O.SEED] + [O.FIXED] * 6, dtype=np.int8)
    return O.Sites(P, np.tile(np.eye(2), (7, 1, 1)), kind, np.zeros(7, dtype=np.int64), T)


def test_collapse_refuses_a_fold():
    """Re-fanning the star of seed 0 from site 1 would invert (1, c, d) for the reflex
    d = (-0.2, -0.3), and is valid for d = (-0.2, -1)."""
    opt = O.SeedOptimiser(None, lambda x: np.tile(np.eye(2), (len(x), 1, 1)))
    s = _star([-0.2, -0.3])
    _assert_valid(s.P, s.T)
    T0 = s.T.copy()
    assert _collapse(opt, s) == 0
    assert np.array_equal(s.T, T0) and len(s.P) == 7
    s = _star([-0.2, -1.0])
    assert _collapse(opt, s) == 1
    assert len(s.P) == 6 and len(s.T) == 4
    _assert_valid(s.P, s.T)


def test_collapse_keeps_the_triangulation_valid_on_a_random_cloud():
    rng = np.random.default_rng(7)
    frame = np.array([[-1, -1], [2, -1], [2, 2], [-1, 2]], dtype=float)
    P = np.vstack([frame, rng.random((400, 2))])
    T = _ccw(P, Delaunay(P).simplices)
    kind = np.full(len(P), O.SEED, dtype=np.int8)
    kind[:4] = O.FRAME
    M = np.tile(np.eye(2) * 400.0, (len(P), 1, 1))     # unit = 0.05: many short edges
    s = O.Sites(P, M, kind, np.zeros(len(P), dtype=np.int64), T)
    opt = O.SeedOptimiser(None, lambda x: np.tile(np.eye(2) * 400.0, (len(x), 1, 1)))
    done = _collapse(opt, s)
    assert done > 20
    assert len(s.P) == 404 - done
    _assert_valid(s.P, s.T)


def _seeded(cycles, settle=0):
    domain, raw = examples.shock()
    field = graded(raw, 1.3, domain.bbox)
    ref = Refiner(domain, field, RefineOptions(seed_cycles=cycles, seed_settle=settle))
    ref.seed()
    tri = ref.tri
    return domain, field, ref, tri.P[: tri.n].copy(), tri.T[tri.live_ids()].copy()


def _share_unit(P, T, field):
    M = field(P)
    E = np.unique(np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1), axis=0)
    d = P[E[:, 1]] - P[E[:, 0]]
    Mm = 0.5 * (M[E[:, 0]] + M[E[:, 1]])
    length = np.sqrt(np.einsum("ni,nij,nj->n", d, Mm, d))
    return float(np.mean((length > 1 / math.sqrt(2)) & (length < math.sqrt(2))))


def test_optimised_seeds_keep_fixed_sites_clearance_and_get_more_unit_edges():
    domain, field, _, P0, T0 = _seeded(0)
    domain, field, ref, P, T = _seeded(8, 3)
    param = np.asarray(ref.site_param)
    n_fixed = int(np.isfinite(param).sum())              # curve and PRCG sites come first
    assert np.isfinite(param[:n_fixed]).all()
    assert np.array_equal(P[:n_fixed], P0[:n_fixed])     # never moved, same ids
    assert np.array_equal(P[-8:], P0[-8:])               # the frame
    _assert_valid(P, T)
    seeds = np.arange(n_fixed, len(P) - 8)
    from anisomesh.voronoi.seeding import _clear_of, inside_domain
    assert inside_domain(domain, P[seeds]).all()
    assert _clear_of(P[seeds], field(P[seeds]), P[:n_fixed], field(P[:n_fixed]), O.CLEARANCE - 1e-9).all()
    assert ref.stats["seed_split"] > 0 and ref.stats["seed_collapsed"] > 0 and ref.stats["seed_relocated"] > 0

    def inner(Pz, Tz):
        return Tz[~(Tz >= len(Pz) - 8).any(axis=1)]
    assert _share_unit(P, inner(P, T), field) > _share_unit(P0, inner(P0, T0), field) + 0.05
    from anisomesh.voronoi.predicates import metric_angles
    def median_angle(Pz, Tz):
        Tz = inner(Pz, Tz)
        return np.median(metric_angles(Pz[Tz], field(Pz[Tz].reshape(-1, 2)).reshape(-1, 3, 2, 2)).min(axis=1))
    assert median_angle(P, T) > median_angle(P0, T0)


def test_relocation_only_cycles_keep_the_sites_and_raise_the_angles():
    from anisomesh.voronoi.predicates import metric_angles
    _, field, ref0, P0, T0 = _seeded(7, 0)
    _, field, ref, P, T = _seeded(7, 3)
    assert ref.stats["seed_settle_cycles"] == 3 and ref0.stats["seed_settle_cycles"] == 0
    assert ref.stats["seed_split"] == ref0.stats["seed_split"]          # same topology steps
    assert ref.stats["seed_collapsed"] == ref0.stats["seed_collapsed"]
    assert len(P) == len(P0)
    _assert_valid(P, T)

    def min_angles(Pz, Tz):
        Tz = Tz[~(Tz >= len(Pz) - 8).any(axis=1)]
        return np.degrees(metric_angles(Pz[Tz], field(Pz[Tz].reshape(-1, 2)).reshape(-1, 3, 2, 2)).min(axis=(1, 2)))
    a0, a = min_angles(P0, T0), min_angles(P, T)
    # settling lifts the poor tail, which refinement would otherwise have to mend, and does
    # not lower the bulk
    assert np.median(a) > np.median(a0)
    # (the 1st percentile rose by more than 1 degree on the uniform-grid gradation, by 0.9 on the
    # graded-lines one, whose field is coarser: expected count 2098, not 2289)
    assert np.percentile(a, 1) > np.percentile(a0, 1) + 0.5
    assert np.mean(a < 30.0) < 0.85 * np.mean(a0 < 30.0)


def test_seeding_drops_candidates_that_encroach_a_curve_edge():
    """``interior_sites`` with a guard: no kept site is closer, in its own metric, to a guard
    point than that point's radius; without the guard some are (the lattice of a fine metric
    next to a coarsely sampled circle puts points between the curve sites)."""
    from anisomesh.geometry import CircularArc, Domain, Segment
    from anisomesh.voronoi.predicates import dist2
    from anisomesh.voronoi.seeding import interior_sites

    outer = [Segment((-1, -1), (1, -1)), Segment((1, -1), (1, 1)), Segment((1, 1), (-1, 1)), Segment((-1, 1), (-1, -1))]
    circle = CircularArc((0, 0), 0.5, 0.0, 2 * np.pi)
    d = Domain(outer + [circle])
    metric = am.constant(0.02, 0.02)
    t = np.linspace(0.0, 2 * np.pi, 9)              # curve sites 0.38 apart: 19 metric units
    fixed = np.asarray(circle.point(t[:-1]), dtype=float).reshape(-1, 2)
    Mf = metric(fixed)
    ts = (t[:-1, None] + np.diff(t)[:, None] * np.arange(1, 16) / 16).ravel()
    z = np.asarray(circle.point(ts), dtype=float).reshape(-1, 2)
    a = np.repeat(np.arange(8), 15)
    b = (a + 1) % 8
    r2 = np.minimum(dist2(z, fixed[a], Mf[a]), dist2(z, fixed[b], Mf[b]))

    def encroaching(X):
        MX = metric(X)
        return sum(int(np.any(dist2(z, X[i], MX[i]) < r2)) for i in range(len(X)))

    assert encroaching(interior_sites(d, metric, fixed, Mf)) > 0
    assert encroaching(interior_sites(d, metric, fixed, Mf, guard=(z, r2))) == 0


def test_odt_points_measure_each_triangle_in_its_own_metric():
    """Against the definition: per triangle, the circumcentre and area in the mean of its
    vertex tensors (linear solve for the centre), then the area-weighted mean per site."""
    rng = np.random.default_rng(5)
    P = rng.random((40, 2))
    T = _ccw(P, Delaunay(P).simplices)
    h = 0.02 + 0.2 * P[:, 0]                                   # a graded, turning field
    M = np.zeros((len(P), 2, 2))
    for i, (_, y) in enumerate(P):
        c, s_ = math.cos(3 * y), math.sin(3 * y)
        R = np.array([[c, -s_], [s_, c]])
        M[i] = R @ np.diag([1 / h[i] ** 2, 4 / h[i] ** 2]) @ R.T
    want_acc, want_w = np.zeros((len(P), 2)), np.zeros(len(P))
    for t in T:
        Mt = M[t].mean(axis=0)
        a, b, c = P[t]
        # |x - a|_Mt = |x - b|_Mt = |x - c|_Mt: two linear equations for the centre x
        A = 2.0 * np.array([(b - a) @ Mt, (c - a) @ Mt])
        rhs = np.array([b @ Mt @ b - a @ Mt @ a, c @ Mt @ c - a @ Mt @ a])
        centre = np.linalg.solve(A, rhs)
        (ux, uy), (wx, wy) = b - a, c - a
        area = 0.5 * abs(ux * wy - uy * wx) * math.sqrt(np.linalg.det(Mt))
        for v in t:
            want_acc[v] += area * centre
            want_w[v] += area
    want = want_acc / want_w[:, None]
    assert np.allclose(O.odt_points(P, M, T), want, rtol=0, atol=1e-9)
    # a site in no triangle has no ODT point
    z = O.odt_points(np.vstack([P, [[2.0, 2.0]]]), np.vstack([M, M[:1]]), T)
    assert np.isnan(z[-1]).all() and np.isfinite(z[:-1]).all()


def test_interior_sites_keep_their_clearance_and_spacing_for_either_radius():
    """The seeding's one pair search serves a clearance from the fixed sites and a spacing
    between the sites that differ (each pair tested at its own radius): every site is clear
    of the fixed ones, no two closer than the spacing in either metric, and a larger
    clearance drops sites near the curves."""
    from anisomesh.voronoi.initial import curve_sites
    from anisomesh.voronoi.predicates import dist2
    from anisomesh.voronoi.seeding import _clear_of, interior_sites
    domain, raw = examples.shock()
    field = graded(raw, 1.3, domain.bbox)
    F = curve_sites(domain, field, 1.0)[0]
    MF = field(F)
    counts = []
    for clearance, spacing in ((0.8, 0.8), (2.0, 0.8), (0.8, 1.2)):
        X = interior_sites(domain, field, F, MF, spacing_min=spacing, clearance=clearance)
        MX = field(X)
        assert _clear_of(X, MX, F, MF, clearance - 1e-9).all()
        i, j = np.triu_indices(len(X), 1)
        d2 = np.minimum(dist2(X[i], X[j], MX[j]), dist2(X[j], X[i], MX[i]))
        assert d2.min() >= spacing * spacing * (1 - 1e-9)
        counts.append(len(X))
    assert counts[1] < counts[0] and counts[2] < counts[0]
