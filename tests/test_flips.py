"""Flip candidates and flip rounds toward the averaged-metric dual (voronoi/flips.py)."""
import numpy as np
import pytest
from scipy.linalg import sqrtm
from scipy.spatial import ConvexHull, Delaunay

from anisomesh.voronoi.flips import flip_candidates, flip_rounds
from anisomesh.voronoi.triangulation import DualTriangulation, orient_rows


def _random_tensors(n: int, rng) -> np.ndarray:
    """SPD tensors with sizes 0.05-0.5 and random directions (anisotropy up to 10)."""
    h1, h2 = rng.uniform(0.05, 0.5, n), rng.uniform(0.05, 0.5, n)
    th = rng.uniform(0, np.pi, n)
    R = np.stack([np.stack([np.cos(th), -np.sin(th)], -1), np.stack([np.sin(th), np.cos(th)], -1)], -2)
    D = np.zeros((n, 2, 2))
    D[:, 0, 0], D[:, 1, 1] = 1 / h1 ** 2, 1 / h2 ** 2
    return R @ D @ np.transpose(R, (0, 2, 1))


def _smooth_tensors(P: np.ndarray) -> np.ndarray:
    """A smooth field: sizes 0.02-0.2 across a front, directions turning along it."""
    th = 2.0 * P[:, 0]
    h1, h2 = 0.2 * np.ones(len(P)), 0.02 + 0.18 * np.abs(P[:, 1] - 0.5)
    R = np.stack([np.stack([np.cos(th), -np.sin(th)], -1), np.stack([np.sin(th), np.cos(th)], -1)], -2)
    D = np.zeros((len(P), 2, 2))
    D[:, 0, 0], D[:, 1, 1] = 1 / h1 ** 2, 1 / h2 ** 2
    return R @ D @ np.transpose(R, (0, 2, 1))


def _triangulation(n: int, seed: int, smooth: bool = False) -> DualTriangulation:
    rng = np.random.default_rng(seed)
    P = rng.random((n, 2))
    tris = Delaunay(P).simplices.astype(np.int64)
    cw = orient_rows(P[tris[:, 0]], P[tris[:, 1]], P[tris[:, 2]]) < 0
    tris[cw] = tris[cw][:, [0, 2, 1]]                   # counter-clockwise, as the structure wants
    M = _smooth_tensors(P) if smooth else _random_tensors(n, rng)
    return DualTriangulation(P, M, tris)


def _reference(tri: DualTriangulation):
    """Candidates by the definition, edge by edge: map the quadrilateral by the root of its
    averaged tensor, then the plain in-circle test and strict convexity."""
    out = set()
    for t in tri.live_ids():
        for i in range(3):
            u = int(tri.N[t, i])
            if u < 0 or tri.C[t, i] or u < t:
                continue
            p, a, b = (int(tri.T[t, k]) for k in (i, (i + 1) % 3, (i + 2) % 3))
            w = int(sum(tri.T[u]) - a - b)
            F = np.real(sqrtm(0.25 * (tri.M[p] + tri.M[a] + tri.M[b] + tri.M[w])))
            (ax, ay), (bx, by), (cx, cy) = ((F @ (tri.P[v] - tri.P[w])) for v in (p, a, b))
            ra, rb, rc = ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy
            det = ra * (bx * cy - by * cx) - rb * (ax * cy - ay * cx) + rc * (ax * by - ay * bx)
            if det > 0 and ax * by - ay * bx > 0 and cx * ay - cy * ax > 0:
                out.add(frozenset((a, b)))
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_candidates_match_the_mapped_in_circle_test(seed):
    tri = _triangulation(300, seed)
    tri.C[tri.live_ids()[:40], 0] = True      # some curve edges: never candidates
    t, i = flip_candidates(tri, tri.live_ids())
    got = [frozenset((int(tri.T[a, (k + 1) % 3]), int(tri.T[a, (k + 2) % 3]))) for a, k in zip(t, i)]
    assert len(got) == len(set(got)), "an edge between two listed triangles is reported twice"
    want = _reference(tri)
    assert want and set(got) == want


def test_flip_rounds_end_with_a_valid_triangulation_without_candidates():
    # (on a smooth field: with tensors drawn independently per site the averaged-metric
    # criterion is inconsistent between overlapping quadrilaterals and flips can cycle)
    tri = _triangulation(400, 7, smooth=True)
    flips = flip_rounds(tri, tri.live_ids(), rounds=200)
    assert flips > 0
    live = tri.live_ids()
    assert not len(flip_candidates(tri, live)[0])
    P, T = tri.P, tri.T[live]
    area = ((P[T[:, 1], 0] - P[T[:, 0], 0]) * (P[T[:, 2], 1] - P[T[:, 0], 1])
            - (P[T[:, 1], 1] - P[T[:, 0], 1]) * (P[T[:, 2], 0] - P[T[:, 0], 0]))
    assert (area > 0).all()
    assert np.isclose(0.5 * area.sum(), ConvexHull(P[: tri.n]).volume)   # same convex hull, covered once
    for t in live:                                  # links are mutual
        for i in range(3):
            u = tri.N[t, i]
            if u >= 0:
                assert tri.alive[u] and t in tri.N[u]
