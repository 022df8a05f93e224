"""Tests of anisomesh.metric: tensor algebra, validation, builders, gradation, expected count."""
import time

import numpy as np
import pytest
import scipy.linalg as sla
from shapely.geometry import Point, Polygon, box

from anisomesh import metric as am
from anisomesh.errors import MetricError
from anisomesh.metric import tensors as T

RNG = np.random.default_rng(12345)


def random_tensors(n, lo=-6.0, hi=1.0):
    h1, h2 = np.exp(RNG.uniform(lo, hi, n)), np.exp(RNG.uniform(lo, hi, n))
    return T.sizes_to_tensor(h1, h2, RNG.uniform(-np.pi, np.pi, n))


def rel(a, b):
    scale = np.abs(b).max(axis=(-2, -1), keepdims=True)
    return float((np.abs(a - b) / scale).max())


# ----------------------------------------------------------------------------- tensors
def test_sizes_to_tensor_convention():
    M = T.sizes_to_tensor(2.0, 0.5, np.pi / 6)
    u = np.array([np.cos(np.pi / 6), np.sin(np.pi / 6)])
    v = np.array([-u[1], u[0]])
    assert 1 / np.sqrt(u @ M @ u) == pytest.approx(2.0)   # h1 along angle
    assert 1 / np.sqrt(v @ M @ v) == pytest.approx(0.5)
    assert M.shape == (2, 2)
    assert T.sizes_to_tensor(np.ones(5), 2.0, 0.0).shape == (5, 2, 2)


def test_sizes_roundtrip():
    M = random_tensors(500)
    h1, h2, ang = T.tensor_to_sizes(M)
    assert (h1 >= h2).all() and (np.abs(ang) <= np.pi / 2 + 1e-15).all()
    assert rel(T.sizes_to_tensor(h1, h2, ang), M) < 1e-12


def test_deformation_and_bounds():
    M = random_tensors(500)
    F = T.deformation(M)
    assert rel(np.einsum("nji,njk->nik", F, F), M) < 1e-12
    assert np.allclose(F, np.swapaxes(F, 1, 2)) and (np.linalg.det(F) > 0).all()
    lo, hi = T.eig_bounds(M)
    ev = np.linalg.eigvalsh(M)
    assert np.allclose(lo, ev[:, 0], rtol=1e-10) and np.allclose(hi, ev[:, 1], rtol=1e-10)


def test_extreme_anisotropy_keeps_precision():
    M = T.sizes_to_tensor(1.0, 1e-4, 0.3)   # 10^4 : 1, eigenvalues 10^8 apart
    lo, hi = T.eig_bounds(M)
    assert lo == pytest.approx(1.0, rel=1e-6) and hi == pytest.approx(1e8, rel=1e-12)


def test_log_exp():
    M = random_tensors(200)
    L = T.log_tensor(M)
    for i in range(10):
        w, V = np.linalg.eigh(M[i])
        assert np.allclose(L[i], V @ np.diag(np.log(w)) @ V.T, atol=1e-9)
    assert rel(T.exp_tensor(L), M) < 1e-12
    # equal eigenvalues (no gap) are exact
    assert np.allclose(T.log_tensor(4.0 * np.eye(2)), np.log(4.0) * np.eye(2))
    assert np.allclose(T.exp_tensor(np.zeros((3, 2, 2))), np.eye(2))


def test_intersection_by_simultaneous_reduction():
    A, B = random_tensors(300), random_tensors(300)
    R = T.intersect_tensors(A, B)
    for i in range(20):
        # reference: generalized eigenvectors P with P^T A P = I, P^T B P = diag(mu)
        mu, P = sla.eigh(B[i], A[i])
        Pinv = np.linalg.inv(P)
        ref = Pinv.T @ np.diag(np.maximum(1.0, mu)) @ Pinv
        assert np.allclose(R[i], ref, rtol=1e-8, atol=1e-8 * np.abs(ref).max())
    tol = 1e-10 * np.abs(R).max(axis=(1, 2))
    assert (np.linalg.eigvalsh(R - A)[:, 0] > -tol).all()   # smaller sizes win
    assert (np.linalg.eigvalsh(R - B)[:, 0] > -tol).all()
    assert rel(T.intersect_tensors(A, A), A) < 1e-10
    assert rel(T.intersect_tensors(B, A), R) < 1e-9
    big = T.intersect_tensors(A, A / 4.0)                     # A/4 is coarser: A wins
    assert rel(big, A) < 1e-10


# ----------------------------------------------------------------------------- check_metric
def test_check_metric_names_point_and_reason():
    pts = np.array([[0.0, 0.0], [1.0, 2.0], [3.0, 4.0]])
    M = np.tile(np.eye(2), (3, 1, 1))
    assert am.check_metric(M, pts) is not None
    bad = M.copy()
    bad[2] = [[1.0, 0.0], [0.0, -1.0]]
    bad[1] = [[1.0, 0.5], [0.0, 1.0]]
    with pytest.raises(MetricError, match=r"point 1 \(1, 2\) is not symmetric") as info:
        am.check_metric(bad, pts)
    assert info.value.point == (1.0, 2.0)
    bad[1] = np.eye(2)
    with pytest.raises(MetricError, match="point 2 .* not positive definite"):
        am.check_metric(bad, pts)
    bad[0, 0, 0] = np.nan
    with pytest.raises(MetricError, match="point 0 .* not finite"):
        am.check_metric(bad, pts)
    with pytest.raises(MetricError, match="shape"):
        am.check_metric(M[:2], pts)


# ----------------------------------------------------------------------------- builders
def test_constant_and_from_sizes():
    m = am.constant(0.1, 0.01, np.pi / 4)
    pts = RNG.uniform(0, 1, (7, 2))
    M = m(pts)
    assert M.shape == (7, 2, 2) and np.allclose(M, T.sizes_to_tensor(0.1, 0.01, np.pi / 4))
    assert (m.h_min, m.h_max) == (0.01, 0.1) and "constant" in m.describe()
    assert m([0.5, 0.5]).shape == (1, 2, 2)
    with pytest.raises(MetricError):
        am.constant(0.0, 1.0)

    f = am.from_sizes(lambda x, y: (0.1, 0.01 + x, 0.0))    # scalars broadcast
    assert np.allclose(f(pts), T.sizes_to_tensor(0.1, 0.01 + pts[:, 0], 0.0))
    neg = am.from_sizes(lambda x, y: (0.1, x - 0.5, 0.0))
    with pytest.raises(MetricError, match="point"):
        neg(np.array([[0.9, 0.0], [0.1, 0.3]]))


def test_from_expressions():
    m = am.from_expressions("0.1", "0.01 + 0.2*abs(x - 0.5)", "pi/4")
    pts = np.array([[0.5, 0.0], [1.0, 1.0]])
    ref = T.sizes_to_tensor(0.1, [0.01, 0.11], np.pi / 4)
    assert np.allclose(m(pts), ref)


def test_intersect_builder():
    a, b = am.constant(1.0, 0.1, 0.0), am.constant(1.0, 0.1, np.pi / 2)
    m = am.intersect(a, b)
    assert np.allclose(m([[0, 0]])[0], np.eye(2) * 100)
    assert m.h_max == 1.0 and "intersect" in m.describe()


class Circle:
    """A bare protocol curve (only point/derivative/t0/t1), radius r at c."""

    def __init__(self, c, r):
        self.c, self.r, self.t0, self.t1 = np.asarray(c, float), r, 0.0, 2 * np.pi

    def point(self, t):
        t = np.asarray(t, float)
        return self.c + self.r * np.stack([np.cos(t), np.sin(t)], axis=-1)

    def derivative(self, t):
        t = np.asarray(t, float)
        return self.r * np.stack([-np.sin(t), np.cos(t)], axis=-1)


def test_boundary_layer_sizes_and_directions():
    circ = Circle((1.0, 1.0), 0.5)
    m = am.boundary_layer([circ], h_normal=0.01, h_tangent=0.1, growth=1.2)
    assert np.isclose(m.thickness, (0.1 - 0.01) / 0.2)
    ang = RNG.uniform(0, 2 * np.pi, 400)
    dist = RNG.uniform(0, 1.0, 400)
    pts = 1.0 + (0.5 + dist)[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    h1, h2, a = T.tensor_to_sizes(m(pts))
    inside = dist <= m.thickness
    # in the layer: geometric layers across, the tangential size along
    hn = 0.01 + 0.2 * dist
    assert np.allclose(np.minimum(h1, h2)[inside], hn[inside], rtol=1e-10)
    assert np.allclose(np.maximum(h1, h2)[inside], 0.1)
    # beyond it: isotropic, growing at the default gradation bound's rate ln(1.3) per length
    far = 0.1 + np.log(1.3) * (dist - m.thickness)
    assert np.allclose(h1[~inside], far[~inside], rtol=1e-10)
    assert np.allclose(h2[~inside], far[~inside], rtol=1e-10)
    layered = hn < 0.099
    # the small size is radial: the tensor measures the radial unit vector as 1/hn
    radial = np.column_stack([np.cos(ang), np.sin(ang)])
    M = m(pts)
    q = np.einsum("ni,nij,nj->n", radial, M, radial)
    assert np.allclose(1 / np.sqrt(q[layered]), hn[layered], rtol=1e-6)
    # on the curve: direction from the tangent
    on = circ.point(ang[:5])
    h1, h2, _ = T.tensor_to_sizes(m(on))
    assert np.allclose(h2, 0.01) and np.allclose(h1, 0.1)


def test_boundary_layer_with_geometry_segment():
    from anisomesh.geometry import Segment
    seg = Segment((0.0, 0.0), (2.0, 0.0))
    m = am.boundary_layer([seg], 0.001, 0.05, 1.1)
    pts = np.array([[1.0, 0.1], [3.0, 0.0], [-1.0, 1.0]])
    h1, h2, _ = T.tensor_to_sizes(m(pts))
    d = np.array([0.1, 1.0, np.sqrt(2)])
    hn = np.minimum(0.001 + 0.1 * d, 0.05)
    expected = np.where(d <= m.thickness, hn, 0.05 + np.log(1.3) * (d - m.thickness))
    assert np.allclose(np.minimum(h1, h2), expected)


# ----------------------------------------------------------------------------- gradation
def spike(x, y):
    """Isotropic size 0.005 at the centre, jumping to 0.2 beyond radius 0.05."""
    r = np.hypot(x - 0.5, y - 0.5)
    h = np.where(r < 0.05, 0.005, 0.2)
    return h, h, 0.0


def local_spacing(g, pts):
    """The larger side of the grid cell holding each point (the grid lines are graded)."""
    def side(lines, t):
        k = np.clip(np.searchsorted(lines, t) - 1, 0, len(lines) - 2)
        return np.diff(lines)[k]
    return np.maximum(side(g.xs, pts[:, 0]), side(g.ys, pts[:, 1]))


def test_graded_bounds_growth_and_never_coarser():
    raw = am.from_sizes(spike)
    beta = 1.5
    g = am.graded(raw, beta, (0.0, 0.0, 1.0, 1.0))
    assert g.passes < 10 and g.shape[0] * g.shape[1] <= 1_000_000
    # never coarser at the grid nodes ...
    gx, gy = np.meshgrid(g.xs, g.ys)
    nodes = np.column_stack([gx.ravel(), gy.ravel()])
    Gn, Rn = g(nodes), raw(nodes)
    tol = 1e-9 * np.abs(Gn).max(axis=(1, 2))
    assert (np.linalg.eigvalsh(Gn - Rn)[:, 0] > -tol).all()
    # ... and between them only by the half-cell interpolation across the jump
    pts = RNG.uniform(0, 1, (3000, 2))
    G, R = g(pts), raw(pts)
    Li = np.linalg.inv(np.linalg.cholesky(G))
    coarser = np.sqrt(np.linalg.eigvalsh(Li @ R @ np.transpose(Li, (0, 2, 1)))[:, 1])
    assert coarser.max() < 1.45 and np.mean(coarser > 1 + 1e-9) < 0.01
    # isotropic growth from the spike: h(r) <= 0.005 + ln(beta) (r - 0.05), up to the grid's
    # octagonal distance (8 neighbours: within 8.3 %) and interpolation
    r = np.hypot(pts[:, 0] - 0.5, pts[:, 1] - 0.5)
    h = 1 / np.sqrt(T.eig_bounds(G)[0])
    bound = 0.005 + np.log(beta) * np.maximum(r - 0.05, 0)
    far = r > 0.1
    assert (h[far] <= bound[far] * 1.09 + 2 * local_spacing(g, pts)[far]).all()
    # grid paths are never shorter than straight lines, so the bound is not undercut, but
    # for the log-bilinear interpolation between graded lines (a size growing linearly
    # across a cell as long as itself is interpolated geometrically: up to about 6 % below)
    assert (h[far] >= np.minimum(bound[far], 0.2) * 0.93).all()
    # and it does grow: far away it is not uniformly fine
    assert h[r > 0.4].min() > 0.1


def test_graded_clamps_and_accepts_bbox_object():
    class Dom:
        bbox = (0.0, 0.0, 2.0, 1.0)
    g = am.graded(am.constant(0.1, 0.05, 0.3), 1.3, Dom())
    M = g(np.array([[-5.0, 10.0], [1.0, 0.5]]))
    assert np.allclose(M, T.sizes_to_tensor(0.1, 0.05, 0.3), rtol=1e-9)
    with pytest.raises(MetricError):
        am.graded(am.constant(1, 1), 1.5, (0, 0, 0, 1))


def test_graded_grid_follows_the_sizes_not_the_box():
    """A 0.005 spike in a 2.5 x 2.5 box: a uniform grid at the smallest size had 500 x 500
    nodes; the graded lines are fine near the spike only."""
    raw = am.from_sizes(spike)
    start = time.perf_counter()
    g = am.graded(raw, 1.5, (0.0, 0.0, 2.5, 2.5))
    elapsed = time.perf_counter() - start
    assert g.shape[0] * g.shape[1] < 10_000
    assert np.diff(g.xs).min() < 0.0051 and np.diff(g.xs).max() > 0.1
    assert elapsed < 5.0   # ~0.05 s on the dev machine; generous for a loaded CI


def test_graded_keep_directions_preserves_smallest_size():
    def shock(x, y):
        phi_y = -0.5 * np.pi * np.cos(2 * np.pi * y)
        d = np.abs(x - 0.5 - 0.25 * np.sin(2 * np.pi * y)) / np.hypot(1, phi_y)
        return 0.1, 0.005 * 20 ** np.minimum(d / 0.25, 1), np.arctan2(phi_y, 1) + np.pi / 2
    raw = am.from_sizes(shock)
    full = am.graded(raw, 1.5, (0, 0, 1, 1))
    keep = am.graded(raw, 1.5, (0, 0, 1, 1), keep_directions=True)
    assert keep.h_min == pytest.approx(0.005, rel=1e-3)   # nodes near, not on, the shock
    assert full.h_min < 0.005   # intersections of rotated thin ellipses refine
    sq = box(0, 0, 1, 1)
    n_raw, n_full, n_keep = (am.expected_count(m, sq) for m in (raw, full, keep))
    assert n_raw < n_keep < n_full


# ----------------------------------------------------------------------------- count
def test_expected_count_constant_and_holes():
    m = am.constant(0.1, 0.02, 0.7)
    sq = box(0, 0, 2, 1)
    n = am.expected_count(m, sq)
    assert n == pytest.approx(2.0 / (0.1 * 0.02) / (np.sqrt(3) / 4), rel=1e-9)
    holed = sq.difference(Point(1.0, 0.5).buffer(0.3, 256))
    n2 = am.expected_count(m, [holed])
    assert n2 == pytest.approx(holed.area / 0.002 / (np.sqrt(3) / 4), rel=1e-3)

    class Dom:
        regions = [box(0, 0, 1, 1), box(1, 0, 2, 1)]   # adjacent regions
        bbox = (0, 0, 2, 1)
    assert am.expected_count(m, Dom()) == pytest.approx(n, rel=1e-9)
    # the closed form for a Constant agrees with the quadrature of the same tensor as a plain
    # callable (which knows nothing of it)
    quad = am.expected_count(lambda p: m(p), [holed])
    assert n2 == pytest.approx(quad, rel=1e-3)


def test_expected_count_variable_metric_converges():
    # h = 0.01 + 0.1 x (isotropic) on the unit square: integral of 1/h^2 is analytic
    m = am.from_sizes(lambda x, y: (0.01 + 0.1 * x, 0.01 + 0.1 * x, 0.0))
    exact = (1 / 0.01 - 1 / 0.11) / 0.1 / (np.sqrt(3) / 4)
    assert am.expected_count(m, box(0, 0, 1, 1)) == pytest.approx(exact, rel=0.02)
    tri = Polygon([(0, 0), (1, 0), (0, 1)])
    assert am.expected_count(am.constant(0.1, 0.1), tri) == pytest.approx(
        0.5 / 0.01 / (np.sqrt(3) / 4), rel=0.01)
