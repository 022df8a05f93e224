"""Tests of the all-roots anisotropic Voronoi vertex solver (anisomesh.voronoi.conic).

The reference is independent of the solver: scipy's fsolve started from a dense grid of points
around the sites, keeping every start that converges to a real root.
"""
import numpy as np
import pytest
from scipy.optimize import fsolve

from anisomesh.voronoi.conic import (relative_residual, voronoi_vertex_newton_batch,
                                     voronoi_vertices_all_roots, voronoi_vertices_all_roots_batch)


def spd(rng, aniso=10.0):
    th = rng.uniform(0, np.pi)
    h1 = rng.uniform(0.1, 1.0)
    h2 = h1 * rng.uniform(1.0, aniso)
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    return R @ np.diag([1 / h1 ** 2, 1 / h2 ** 2]) @ R.T


def sq_dists(q, P, M):
    return np.array([(q - P[i]) @ M[i] @ (q - P[i]) for i in range(3)])


def brute_roots(P, M, box=6.0, k=11):
    """Real roots within ``box`` site radii of the centroid, by fsolve from a k x k grid."""
    o = P.mean(0)
    L = np.sqrt(((P - o) ** 2).sum(1).max())

    def F(q):
        f = sq_dists(q, P, M)
        return [f[0] - f[1], f[0] - f[2]]

    def J(q):
        g = [2 * M[i] @ (q - P[i]) for i in range(3)]
        return [g[0] - g[1], g[0] - g[2]]

    found = []
    for x in np.linspace(-box, box, k):
        for y in np.linspace(-box, box, k):
            q, _, ier, _ = fsolve(F, o + L * np.array([x, y]), fprime=J, full_output=True,
                                  xtol=1e-13)
            if ier != 1 or np.hypot(*(q - o)) > box * L:
                continue
            f = sq_dists(q, P, M)
            if max(abs(f[0] - f[1]), abs(f[0] - f[2])) / f.max() > 1e-9:
                continue
            if not any(np.hypot(*(q - r)) < 1e-6 * L for r in found):
                found.append(q)
    return found, L


def circumcentre(P, M):
    A = 2 * np.array([(P[1] - P[0]) @ M, (P[2] - P[0]) @ M])
    b = np.array([P[1] @ M @ P[1] - P[0] @ M @ P[0], P[2] @ M @ P[2] - P[0] @ M @ P[0]])
    return np.linalg.solve(A, b)


def check_residuals(roots, P, M):
    for r in roots:
        f = sq_dists(np.array(r), P, M)
        assert max(abs(f[0] - f[1]), abs(f[0] - f[2])) / f.max() <= 1e-10


@pytest.mark.parametrize("close", [False, True])
def test_random_instances_match_brute_force(close):
    rng = np.random.default_rng(7 if close else 3)
    counts = []
    for _ in range(15):
        P = rng.normal(size=(3, 2))
        M = np.array([spd(rng) for _ in range(3)])
        if close:  # neighbouring sites of a mesh: metrics within a few percent
            M = np.array([M[0] * (1 + 0.02 * rng.normal()) + 0.02 * spd(rng) for _ in range(3)])
        roots = voronoi_vertices_all_roots(P[0], M[0], P[1], M[1], P[2], M[2])
        check_residuals(roots, P, M)
        ref, L = brute_roots(P, M)
        for q in ref:
            assert any(np.hypot(*(q - np.array(r))) < 1e-6 * L for r in roots), (P, M, q, roots)
        counts.append(len(roots))
    assert max(counts) >= 2


def test_four_real_roots_occur_and_are_all_found():
    rng = np.random.default_rng(11)
    seen = 0
    for _ in range(200):
        P = rng.normal(size=(3, 2))
        M = np.array([spd(rng, 30) for _ in range(3)])
        roots = voronoi_vertices_all_roots(P[0], M[0], P[1], M[1], P[2], M[2])
        if len(roots) < 4:
            continue
        check_residuals(roots, P, M)
        L = np.sqrt(((P - P.mean(0)) ** 2).sum(1).max())
        far = np.hypot(*(np.array(roots) - P.mean(0)).T).max() / L
        ref, L = brute_roots(P, M, box=max(6.0, 1.2 * far), k=17)
        for q in ref:
            assert any(np.hypot(*(q - np.array(r))) < 1e-6 * L for r in roots)
        seen += 1
        if seen == 3:
            break
    assert seen == 3


def test_identical_metrics_give_the_circumcentre():
    rng = np.random.default_rng(5)
    for _ in range(20):
        P = rng.normal(size=(3, 2))
        Mv = spd(rng, 100)
        roots = voronoi_vertices_all_roots(P[0], Mv, P[1], Mv, P[2], Mv)
        assert len(roots) == 1
        check_residuals(roots, P, np.array([Mv] * 3))
        np.testing.assert_allclose(roots[0], circumcentre(P, Mv), rtol=1e-8, atol=1e-10)


def test_nearly_equal_metrics_find_the_circumcentre_root():
    """Neighbouring sites of a fine mesh: metrics equal up to a relative eps."""
    rng = np.random.default_rng(9)
    for eps in (1e-14, 1e-10, 1e-6, 1e-3):
        done = 0
        while done < 10:
            P = rng.normal(size=(3, 2))
            M0 = spd(rng, 100)
            cc = circumcentre(P, M0)
            L = np.sqrt(((P - P.mean(0)) ** 2).sum(1).max())
            if np.hypot(*(cc - P.mean(0))) > 3 * L:        # keep well-shaped triangles
                continue
            F = np.linalg.cholesky(M0)
            G = [rng.normal(size=(2, 2)) for _ in range(3)]
            M = np.array([F @ (np.eye(2) + eps * (g + g.T)) @ F.T for g in G])
            roots = voronoi_vertices_all_roots(P[0], M[0], P[1], M[1], P[2], M[2])
            check_residuals(roots, P, M)
            # reference: the root fsolve reaches from the unperturbed circumcentre
            ref = fsolve(lambda q: [sq_dists(q, P, M)[0] - sq_dists(q, P, M)[1],
                                    sq_dists(q, P, M)[0] - sq_dists(q, P, M)[2]], cc, xtol=1e-12)
            near = [r for r in roots if np.hypot(*(np.array(r) - ref)) < 1e-8 * L]
            assert len(near) == 1, (eps, roots, ref)
            done += 1


def test_collinear_and_nearly_collinear_sites():
    Mv = np.diag([1.0, 4.0])
    P = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    assert voronoi_vertices_all_roots(P[0], Mv, P[1], Mv, P[2], Mv) == []
    P[1, 1] = 1e-4                                   # circumcentre ~2500 site radii away
    roots = voronoi_vertices_all_roots(P[0], Mv, P[1], Mv, P[2], Mv)
    assert len(roots) == 1
    np.testing.assert_allclose(roots[0], circumcentre(P, Mv), rtol=1e-7)
    # collinear with slightly different metrics: the solutions are real roots or nothing
    M = np.array([Mv, Mv * 1.001, Mv * 0.999])
    P[1, 1] = 0.0
    check_residuals(voronoi_vertices_all_roots(P[0], M[0], P[1], M[1], P[2], M[2]), P, M)


def test_batch_matches_scalar_and_pads_with_nan():
    rng = np.random.default_rng(2)
    P = rng.normal(size=(50, 3, 2))
    M = np.array([[spd(rng) for _ in range(3)] for _ in range(50)])
    out = voronoi_vertices_all_roots_batch(P, M)
    assert out.shape == (50, 4, 2)
    for k in range(50):
        single = voronoi_vertices_all_roots(P[k, 0], M[k, 0], P[k, 1], M[k, 1], P[k, 2], M[k, 2])
        rows = out[k][np.isfinite(out[k, :, 0])]
        assert len(rows) == len(single)
        np.testing.assert_allclose(rows, np.array(single).reshape(-1, 2), rtol=1e-12, atol=1e-12)
    res = relative_residual(np.nan_to_num(out), P, M)
    assert np.all(res[np.isfinite(out[..., 0])] <= 1e-10)


def test_translation_and_scale_invariance():
    rng = np.random.default_rng(4)
    P = rng.normal(size=(20, 3, 2))
    M = np.array([[spd(rng) for _ in range(3)] for _ in range(20)])
    base = voronoi_vertices_all_roots_batch(P, M)
    shift, s = np.array([1e3, -2e3]), 1e-3
    moved = voronoi_vertices_all_roots_batch(shift + s * P, M / s ** 2)
    np.testing.assert_allclose((moved - shift) / s, base, rtol=1e-6, atol=1e-6)


def test_degenerate_inputs_give_no_roots_without_error():
    Mv = np.eye(2)
    p = np.array([0.3, 0.4])
    assert voronoi_vertices_all_roots(p, Mv, p, Mv, [1.0, 0.0], Mv) == []
    assert voronoi_vertices_all_roots(p, Mv, p, Mv, p, Mv) == []
    assert voronoi_vertices_all_roots_batch(np.zeros((0, 3, 2)), np.zeros((0, 3, 2, 2))).shape == (0, 4, 2)


def test_newton_first_try_gives_one_of_the_roots():
    rng = np.random.default_rng(8)
    P = rng.normal(size=(200, 3, 2))
    M = np.array([[spd(rng) for _ in range(3)] for _ in range(200)])
    M[:50] = M[:50, :1]                                 # identical metrics: the circumcentre
    q = voronoi_vertex_newton_batch(P, M)
    allr = voronoi_vertices_all_roots_batch(P, M)
    found = np.all(np.isfinite(q), axis=1)
    assert found[:50].all() and found.sum() > 120
    for k in np.flatnonzero(found):
        L = np.sqrt(((P[k] - P[k].mean(0)) ** 2).sum(1).max())
        assert np.nanmin(np.hypot(*(allr[k] - q[k]).T)) < 1e-7 * max(L, np.hypot(*(q[k] - P[k].mean(0))))
    for k in range(50):
        np.testing.assert_allclose(q[k], circumcentre(P[k], M[k, 0]), rtol=1e-8, atol=1e-10)


def test_thin_layer_root_is_accepted_at_its_rounding_error():
    """Campaign seed 297: two wall sites of a 2,000:1 boundary layer with equal tensors and a
    site one layer above.  Its Voronoi vertex near the triangle (squared distance 0.26) keeps
    a relative residual of about 1e-10 in double precision however far Newton goes (the
    squared distances sum terms 4e6 times larger), and was refused: only the far root
    (squared distance 13.75, with other sites nearer) was returned, and the verifier found
    no Voronoi vertex for a Delaunay triangle."""
    P = np.array([[-0.24481826417621438, -0.03609278738395778], [-0.2267050799985704, -0.0221689045236005],
                  [-0.21359962818822276, -0.012044483462585687]])
    wall = [[1026396282.2491803, -1332429593.215881], [-1332429593.215881, 1729712418.4860282]]
    above = [[591826057.0823793, -768286287.5136107], [-768286287.5136107, 997362038.874704]]
    M = np.array([wall, above, wall])
    roots = voronoi_vertices_all_roots(P[0], M[0], P[1], M[1], P[2], M[2], roundoff=True)
    r2 = sorted(float(sq_dists(np.array(r), P, M)[0]) for r in roots)
    assert len(r2) == 2 and r2[0] < 1.0 and r2[1] > 10.0, r2
    near = voronoi_vertex_newton_batch(P[None], M[None], roundoff=True)[0]
    assert np.isfinite(near).all() and sq_dists(near, P, M)[0] < 1.0
    # the engine's calls keep the strict bound (docs/design.md section 6.3)
    assert len(voronoi_vertices_all_roots(P[0], M[0], P[1], M[1], P[2], M[2])) == 1
    # spurious points stay refused: a point off the root by a relative 1e-6 of the triangle
    off = np.array(min(roots, key=lambda r: sq_dists(np.array(r), P, M)[0])) + 1e-6 * np.array([0.02, 0.0])
    assert relative_residual(off[None, None], P[None], M[None])[0, 0] > 1e-6
