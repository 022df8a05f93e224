"""The engine's sound nearest-site index (``anisomesh.voronoi.search``) against brute force."""
import numpy as np
import pytest

from anisomesh.voronoi import search
from anisomesh.voronoi.predicates import dist2
from anisomesh.voronoi.search import CLASS_TREE_SITES, SiteIndex, Targets


@pytest.fixture(params=["numpy", "compiled"])
def search_path(request, monkeypatch):
    """Each unpadded search both ways: the numpy buckets, and the compiled search
    (``voronoi.search_compiled``, taken when numba is loaded; skipped without numba)."""
    if request.param == "compiled":
        pytest.importorskip("numba")
        from anisomesh.voronoi.search_compiled import compiled_pairs
        assert compiled_pairs() is not None
    monkeypatch.setattr(search.accel, "loaded", lambda: request.param == "compiled")
    return request.param


def _rotating_metrics(P: np.ndarray, ratio: float) -> np.ndarray:
    """Sizes 0.02 x 0.02*ratio, the long axis turning with x, and growing with y."""
    th = 3.0 * P[:, 0]
    h1 = 0.02 * (1 + 4 * P[:, 1])
    h2 = h1 * ratio
    c, s = np.cos(th), np.sin(th)
    U = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    D = np.zeros((len(P), 2, 2))
    D[:, 0, 0], D[:, 1, 1] = 1 / h1 ** 2, 1 / h2 ** 2
    return U @ D @ U.transpose(0, 2, 1)


def _brute(q, r2, P, M):
    d = dist2(q[:, None, :], P[None, :, :], M[None, :, :, :])
    return {(int(i), int(j)) for i, j in zip(*np.nonzero(d < r2[:, None]))}


@pytest.mark.parametrize("ratio", [1.0, 8.0, 50.0])
def test_pairs_within_finds_exactly_the_close_pairs(ratio, search_path):
    rng = np.random.default_rng(int(ratio))
    P = rng.random((1500, 2))
    M = _rotating_metrics(P, ratio)
    q = rng.random((700, 2)) * 1.2 - 0.1          # some queries outside the sites' box
    r2 = rng.uniform(0.0, 4.0, len(q))
    qi, w = SiteIndex(P, M).pairs_within(q, r2)
    got = set(zip(qi.tolist(), w.tolist()))
    assert len(got) == len(qi)                    # no pair twice
    assert got == _brute(q, r2, P, M)


@pytest.mark.parametrize("spread", [1.0, 30.0])
def test_one_bucket_whose_reach_holds_every_query_or_not(spread, search_path):
    """A constant 10:1 metric makes one bucket: queries all within its reach skip the query
    grid, queries spread far beyond it take it; both give brute force's pairs."""
    rng = np.random.default_rng(7)
    P = rng.random((800, 2))
    M = np.tile(_rotating_metrics(np.array([[0.2, 0.3]]), 10.0), (len(P), 1, 1))
    q = 0.5 + (rng.random((600, 2)) - 0.5) * spread
    r2 = rng.uniform(0.0, 3.0, len(q))
    index = SiteIndex(P, M)
    assert len(index.buckets) == 1 and not index.small_buckets
    qi, w = index.pairs_within(q, r2)
    got = set(zip(qi.tolist(), w.tolist()))
    assert len(got) == len(qi) and got == _brute(q, r2, P, M) and got


def test_pairs_within_radii_spread_over_decades(search_path):
    """Queries whose radii span a factor 1000 (searched in radius classes) give the same
    pairs as brute force, zero radii included."""
    rng = np.random.default_rng(3)
    P = rng.random((1200, 2))
    M = _rotating_metrics(P, 20.0)
    q = rng.random((500, 2))
    r2 = 10.0 ** rng.uniform(-6.0, 0.5, len(q))
    r2[:5] = 0.0
    qi, w = SiteIndex(P, M).pairs_within(q, r2)
    got = set(zip(qi.tolist(), w.tolist()))
    assert len(got) == len(qi) and got == _brute(q, r2, P, M)


def test_small_buckets_are_searched_together_soundly_with_and_without_pad(search_path):
    """A field with many small buckets (grouped) and some large ones: the pairs are exactly
    brute force's, and with ``pad`` no site closer than sqrt(r2) to a point within ``pad`` of
    the query is missed."""
    rng = np.random.default_rng(7)
    P = rng.random((600, 2))
    M = _rotating_metrics(P, 8.0)
    index = SiteIndex(P, M)
    assert index.groups and index.buckets
    q = rng.random((250, 2))
    r2 = rng.uniform(0.0, 3.0, len(q))
    qi, w = index.pairs_within(q, r2)
    assert set(zip(qi.tolist(), w.tolist())) == _brute(q, r2, P, M)
    pad = rng.uniform(0.0, 0.01, len(q))
    qi, w = index.pairs_within(q, r2, pad)
    got = set(zip(qi.tolist(), w.tolist()))
    for _ in range(2):
        ang, rad = rng.uniform(0, 2 * np.pi, len(q)), pad * np.sqrt(rng.random(len(q)))
        z = q + rad[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
        assert _brute(z, r2, P, M) <= got


def test_a_turning_thin_layer_is_bucketed_coarser_not_searched_euclidean(search_path):
    """Sites of a 1000:1 layer whose direction turns along a circle fall in many classes of
    a few sites each; they are bucketed again in wider cells instead of the Euclidean
    groups (whose balls are one tangential size wide), and the pairs, padded or not, are
    still exactly brute force's."""
    rng = np.random.default_rng(11)
    th = rng.uniform(0.0, 2.0 * np.pi, 3000)
    rad = 1.0 + 0.02 * rng.random(len(th)) ** 3
    P = np.column_stack([rad * np.cos(th), rad * np.sin(th)])
    hn = 2e-5 * (1.0 + 200.0 * (rad - 1.0) / 0.02)
    ht = np.full(len(th), 0.02)
    c, s = np.cos(th), np.sin(th)
    U = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    D = np.zeros((len(P), 2, 2))
    D[:, 0, 0], D[:, 1, 1] = 1 / hn ** 2, 1 / ht ** 2
    M = U @ D @ U.transpose(0, 2, 1)
    index = SiteIndex(P, M)
    grouped = sum(len(g[0]) for g in index.groups)
    assert grouped < 0.25 * len(P)          # 86 % without the coarser cells
    q = P[rng.integers(0, len(P), 400)] + rng.normal(0.0, 1e-4, (400, 2))
    r2 = rng.uniform(0.0, 3.0, len(q))
    qi, w = index.pairs_within(q, r2)
    assert set(zip(qi.tolist(), w.tolist())) == _brute(q, r2, P, M)
    pad = rng.uniform(0.0, 1e-5, len(q))
    got = set(zip(*(a.tolist() for a in index.pairs_within(q, r2, pad))))
    assert _brute(q, r2, P, M) <= got


def test_pairs_within_degenerate_query_sets(search_path):
    rng = np.random.default_rng(3)
    P = rng.random((400, 2))
    M = _rotating_metrics(P, 5.0)
    index = SiteIndex(P, M)
    line = np.column_stack([np.linspace(0, 1, 300), np.full(300, 0.5)])   # zero height
    r2 = np.full(len(line), 2.0)
    qi, w = index.pairs_within(line, r2)
    assert set(zip(qi.tolist(), w.tolist())) == _brute(line, r2, P, M)
    one = np.array([[0.3, 0.7]])
    qi, w = index.pairs_within(one, np.array([9.0]))
    assert set(zip(qi.tolist(), w.tolist())) == _brute(one, np.array([9.0]), P, M)
    qi, w = index.pairs_within(np.zeros((0, 2)), np.zeros(0))
    assert len(qi) == len(w) == 0
    far = np.array([[50.0, 50.0]])
    assert len(index.pairs_within(far, np.array([1.0]))[0]) == 0


def test_any_closer_ignores_the_owners(search_path):
    rng = np.random.default_rng(5)
    P = rng.random((300, 2))
    M = _rotating_metrics(P, 3.0)
    index = SiteIndex(P, M)
    q = rng.random((200, 2))
    d = dist2(q[:, None, :], P[None], M[None])
    nearest2 = np.argsort(d, axis=1)[:, :2]
    r2 = d[np.arange(len(q)), nearest2[:, 1]]            # the second-nearest site's distance
    owners = np.column_stack([nearest2, nearest2[:, 1]])
    # only the nearest site is closer than the second, and both are owners
    assert not index.any_closer(q, r2, owners).any()
    hit = index.any_closer(q, r2, np.column_stack([nearest2[:, 1]] * 3))
    assert hit.all()


def _near_ties(P, M, rng, spread):
    """Queries near sites, each with a radius 1e-11 beyond its own site's distance."""
    j = rng.integers(0, len(P), len(P))
    q = P[j] + rng.normal(0.0, spread, P.shape)
    return j, q, dist2(q, P[j], M[j]) * (1 + 1e-11)


def test_near_ties_far_from_the_origin_are_found(search_path):
    rng = np.random.default_rng(0)
    P = 1e6 + rng.random((2000, 2)) * 0.1
    M = np.tile(np.eye(2) / 0.002 ** 2, (2000, 1, 1))
    j, q, r2 = _near_ties(P, M, rng, 0.003)
    qi, w = SiteIndex(P, M).pairs_within(q, r2)
    found = set(zip(qi.tolist(), w.tolist()))
    assert all((k, int(s)) in found for k, s in enumerate(j))


@pytest.mark.parametrize("ratio", [1e3, 1e5, 1e6])
def test_near_ties_in_extremely_anisotropic_metrics_are_found(ratio, search_path):
    rng = np.random.default_rng(1)
    th, h1 = 0.3, 1e-4
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    M0 = R @ np.diag([1 / h1 ** 2, 1 / (h1 * ratio) ** 2]) @ R.T
    P = rng.random((3000, 2))
    M = np.tile(M0, (3000, 1, 1))
    j, q, r2 = _near_ties(P, M, rng, 2e-4)
    qi, w = SiteIndex(P, M).pairs_within(q, r2)
    found = set(zip(qi.tolist(), w.tolist()))
    assert all((k, int(s)) in found for k, s in enumerate(j))


def test_non_finite_radii_are_refused():
    P = np.random.default_rng(2).random((50, 2))
    index = SiteIndex(P, np.tile(np.eye(2), (50, 1, 1)))
    with pytest.raises(ValueError):
        index.pairs_within(P[:3], np.array([1.0, np.inf, 1.0]))


def test_padded_pairs_include_every_site_close_to_a_point_near_the_query():
    """With ``pad``, every site closer than sqrt(r2) to some point within pad of a query is
    returned (probed at points on the circle of radius pad about each query), and every pair
    returned is within sqrt(r2) + sqrt(largest eigenvalue of any tensor) pad of the query."""
    rng = np.random.default_rng(7)
    P = rng.random((1500, 2))
    M = _rotating_metrics(P, 8.0)
    index = SiteIndex(P, M)
    q = rng.uniform(0, 1, (300, 2))
    r2 = rng.uniform(0.5, 4.0, 300)
    pad = rng.uniform(0.0, 0.02, 300)
    got = {(int(i), int(j)) for i, j in zip(*index.pairs_within(q, r2, pad=pad))}
    for phi in np.linspace(0, 2 * np.pi, 24, endpoint=False):
        probe = q + pad[:, None] * np.array([np.cos(phi), np.sin(phi)])
        assert _brute(probe, r2, P, M) <= got
    lmax = np.linalg.eigvalsh(M)[:, 1]
    qi, w = (np.asarray(x) for x in zip(*sorted(got)))
    d2 = dist2(q[qi], P[w], M[w])
    bound = np.sqrt(r2[qi]) + np.sqrt(lmax.max()) * pad[qi]
    assert (np.sqrt(d2) < bound * (1 + 1e-9)).all()


def test_targets_reached_as_brute_force_finds():
    """Sites reaching fixed points (in the sites' metrics, radii per point): round sites and
    those of small tensor classes by Euclidean balls, the 40:1 class of 200 sites in its own
    coordinates; asked again in another order, the kept class tree gives the same."""
    rng = np.random.default_rng(11)
    X = rng.random((900, 2))
    r2 = rng.uniform(0.0, 1.0, len(X))
    Z = rng.random((600, 2)) * 1.2 - 0.1
    kind = np.arange(len(Z)) % 3
    MZ = np.where((kind == 0)[:, None, None], _rotating_metrics(Z, 1.0), _rotating_metrics(Z, 12.0))
    MZ[kind == 2] = _rotating_metrics(np.array([[0.3, 0.5]]), 40.0)[0]
    d = dist2(X[:, None, :], Z[None, :, :], MZ[None, :, :, :])
    want = (d < r2[:, None]).any(axis=0)
    targets = Targets(X, r2)
    assert targets.reached(Z, MZ).tolist() == want.tolist()
    assert len(targets._trees) == 1 and CLASS_TREE_SITES <= 200
    assert targets.reached(Z[::-1], MZ[::-1]).tolist() == want[::-1].tolist()
    for k in range(3):
        assert 0 < want[kind == k].sum() < (kind == k).sum()


def test_near_cells_keeps_every_query_within_reach_and_drops_non_finite_ones():
    """The occupancy filter of a bucket's neighbourhood: a query within ``reach`` (Euclidean)
    of a site is kept, also on cell borders and just beyond the sites' box; a query more
    than three cells beyond the sites' box, or a NaN or infinite one, is dropped."""
    rng = np.random.default_rng(7)
    for trial in range(40):
        P = rng.random((int(rng.integers(1, 60)), 2)) * rng.uniform(0.1, 3.0, 2)
        index = SiteIndex(P, np.tile(np.eye(2), (len(P), 1, 1)))
        ids = np.arange(len(P))
        reach = float(rng.uniform(0.01, 0.5))
        q = np.vstack([rng.random((400, 2)) * 6.0 - 2.0,
                       P.min(axis=0) + reach * rng.integers(-4, 40, (60, 2)),       # on cell borders
                       [[np.nan, 0.0], [np.inf, 0.5], [-np.inf, np.nan], [0.5, -np.inf]]])
        keep = index._near_cells(ids, q[:, 0].copy(), q[:, 1].copy(), reach)
        finite = np.isfinite(q).all(axis=1)
        assert not keep[~finite].any()
        near = np.zeros(len(q), dtype=bool)
        near[finite] = (np.hypot(*(q[finite][:, None] - P[None]).transpose(2, 0, 1)) <= reach).any(axis=1)
        assert keep[near].all(), trial
        lo, hi = P.min(axis=0) - 3.5 * reach, P.max(axis=0) + 3.5 * reach
        far = finite & ((q < lo) | (q > hi)).any(axis=1)
        assert not keep[far].any(), trial


def test_median_is_numpys_to_the_bit():
    """_small_pairs' median (partition and the mean of the middle values) gives np.median's
    bits: which queries count as wide must not move."""
    from anisomesh.voronoi.search import _median

    rng = np.random.default_rng(3)
    for n in list(range(1, 40)) + [1000, 1001]:
        for _ in range(20):
            v = rng.random(n) * 10.0 ** rng.uniform(-6, 6, n)
            assert _median(v) == float(np.median(v))


def test_the_compiled_search_returns_the_numpy_searchs_pairs(monkeypatch):
    """On a packing like the seeding's (a thin turning field, many buckets, big and small),
    with one radius and with radii spread over decades, the compiled search returns the numpy
    search's pairs: the same set, each once."""
    pytest.importorskip("numba")
    rng = np.random.default_rng(4)
    P = rng.random((6000, 2))
    M = _rotating_metrics(P, 30.0)
    index = SiteIndex(P, M)
    assert len(index.buckets) > 20 and index.small_buckets
    for r2 in (np.full(len(P), 0.64), 10.0 ** rng.uniform(-4.0, 0.7, len(P))):
        got = {}
        for mode in ("numpy", "compiled"):
            monkeypatch.setattr(search.accel, "loaded", lambda: mode == "compiled")
            qi, w = index.pairs_within(P, r2)
            got[mode] = (set(zip(qi.tolist(), w.tolist())), len(qi))
        assert got["compiled"] == got["numpy"] and got["numpy"][1] > len(P)


def test_zero_radii_and_coincident_points_both_ways(search_path):
    """Zero radii (no pair can pass ``d < 0``), and queries at the sites themselves with
    radii just above zero, give brute force's pairs on either search."""
    rng = np.random.default_rng(9)
    P = rng.random((300, 2))
    M = _rotating_metrics(P, 40.0)
    index = SiteIndex(P, M)
    for r2 in (np.zeros(len(P)), np.full(len(P), 1e-300)):
        qi, w = index.pairs_within(P.copy(), r2)
        assert set(zip(qi.tolist(), w.tolist())) == _brute(P, r2, P, M)
    same = SiteIndex(np.zeros((5, 2)), np.tile(np.eye(2), (5, 1, 1)))
    qi, w = same.pairs_within(np.zeros((3, 2)), np.zeros(3))
    assert len(qi) == 0
