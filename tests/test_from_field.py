"""``metric.from_field`` and ``NodalMetric``: interpolation, point location, the JSON round
trip, options, errors, and triangle counts of generated meshes against ``target``.  Every
mesh made here is verified."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

import anisomesh
from anisomesh import metric as am
from anisomesh.errors import MetricError
from anisomesh.geometry import CircularArc, Domain, Segment
from anisomesh.metric import NodalMetric, from_field
from anisomesh.metric.locate import MeshLocator
from anisomesh.metric.tensors import eig_bounds, exp_tensor, log_tensor, sizes_to_tensor


def rectangle(w=1.0, h=1.0):
    c = [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)]
    return [Segment(c[i], c[(i + 1) % 4]) for i in range(4)]


def verified(domain, metric):
    mesh = anisomesh.generate(domain, metric)
    report = anisomesh.verify(mesh, domain, mesh.metric)
    assert report.ok, str(report)
    return mesh


@pytest.fixture(scope="module")
def square():
    d = Domain(rectangle())
    return d, verified(d, am.constant(0.08, 0.08))


def tensors_at(p):
    return sizes_to_tensor(0.05 + 0.2 * p[:, 0], 0.02 + 0.05 * p[:, 1], p[:, 0] + 2 * p[:, 1])


def test_nodal_metric_interpolates_log_euclidean(square):
    _, mesh = square
    nm = NodalMetric(mesh.points, mesh.triangles, tensors_at(mesh.points))
    assert np.allclose(nm(mesh.points), nm.tensors, rtol=1e-12, atol=0)
    rng = np.random.default_rng(1)
    t = rng.integers(len(mesh.triangles), size=200)
    w = rng.dirichlet([1, 1, 1], size=200)
    corners = mesh.triangles[t]
    q = np.einsum("qk,qkd->qd", w, mesh.points[corners])
    expected = exp_tensor(np.einsum("qk,qkij->qij", w, log_tensor(nm.tensors[corners])))
    assert np.allclose(nm(q), expected, rtol=1e-10, atol=0)
    lam_min, lam_max = eig_bounds(nm(q))
    assert lam_max.max() <= 1.0 / nm.h_min ** 2 * (1 + 1e-12)
    assert lam_min.min() >= 1.0 / nm.h_max ** 2 * (1 - 1e-12)


def test_outside_points_take_the_nearest_node(square):
    _, mesh = square
    nm = NodalMetric(mesh.points, mesh.triangles, tensors_at(mesh.points))
    q = np.array([[-0.3, 0.5], [1.2, 1.4], [0.5, -1e-3]])
    near = np.argmin(((q[:, None] - mesh.points[None]) ** 2).sum(axis=2), axis=1)
    assert np.array_equal(nm(q), nm.tensors[near])


def test_locator_agrees_with_brute_force():
    d = Domain(rectangle(2, 1) + [CircularArc((1.0, 0.5), 0.25, 0.0, 2 * math.pi)])
    mesh = verified(d, am.constant(0.1, 0.03, 0.5))
    loc = MeshLocator(mesh.points, mesh.triangles)
    rng = np.random.default_rng(2)
    q = np.vstack([rng.uniform([-0.2, -0.2], [2.2, 1.2], size=(3000, 2)), mesh.points[:50]])
    tri, bary = loc.locate(q)
    P = mesh.points[mesh.triangles]
    e1, e2 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    d0 = q[:, None] - P[None, :, 0]
    l1 = (d0[..., 0] * e2[:, 1] - d0[..., 1] * e2[:, 0]) / det
    l2 = (e1[:, 0] * d0[..., 1] - e1[:, 1] * d0[..., 0]) / det
    score = np.minimum(np.minimum(l1, l2), 1 - l1 - l2)
    inside = score.max(axis=1) >= -1e-10
    assert np.array_equal(tri >= 0, inside)
    assert (score[np.flatnonzero(inside), tri[inside]] >= -1e-10).all()
    assert np.allclose(np.einsum("qk,qkd->qd", bary[inside], P[tri[inside]]), q[inside], atol=1e-12)
    assert ((tri < 0) == ~inside).any()  # the hole and the margin hold outside points


def test_to_dict_round_trips_bit_for_bit(square):
    _, mesh = square
    p6, t6 = mesh.to_tria6()
    nm = from_field(p6, t6, np.sin(4 * p6[:, 0]) * p6[:, 1], target=600)
    back = NodalMetric.from_dict(json.loads(json.dumps(nm.to_dict())))
    assert back.triangles.shape[1] == 3 and np.array_equal(back.tensors, nm.tensors)
    q = np.random.default_rng(3).uniform(-0.1, 1.1, size=(2000, 2))
    assert np.array_equal(back(q), nm(q))
    with pytest.raises(MetricError, match="not a NodalMetric"):
        NodalMetric.from_dict({"kind": "other"})


def test_linear_field_gives_a_uniform_isotropic_metric(square):
    _, mesh = square
    nm = from_field(mesh.points, mesh.triangles, 3 * mesh.points[:, 0] - mesh.points[:, 1], target=500)
    lam_min, lam_max = eig_bounds(nm.tensors)
    assert np.allclose(lam_min, lam_max, rtol=1e-9) and np.allclose(lam_max, lam_max[0], rtol=1e-9)


def test_options_clamp_sizes_and_cap_anisotropy(square):
    _, mesh = square
    u = np.tanh(20 * (mesh.points[:, 1] - 0.5))
    free = from_field(mesh.points, mesh.triangles, u, target=800)
    lo, hi = eig_bounds(free.tensors)
    assert np.sqrt(hi / lo).max() > 8           # the layer asks for thin elements
    capped = from_field(mesh.points, mesh.triangles, u, target=800, max_ratio=4.0, h_min=0.01, h_max=0.2)
    lo, hi = eig_bounds(capped.tensors)
    assert np.sqrt(hi / lo).max() <= 4.0 * (1 + 1e-9)
    assert 1 / np.sqrt(hi.max()) >= 0.01 * (1 - 1e-9) and 1 / np.sqrt(lo.min()) <= 0.2 * (1 + 1e-9)
    # L-infinity puts relatively more of the budget into the layer than L2
    inf = from_field(mesh.points, mesh.triangles, u, target=800, norm=math.inf)
    layer, flat = np.argmin(np.abs(u)), np.argmax(np.abs(u))
    def density(m):
        return np.sqrt(np.linalg.det(m.tensors))
    assert density(inf)[layer] / density(inf)[flat] > density(free)[layer] / density(free)[flat]


def test_several_fields_are_intersected(square):
    _, mesh = square
    p = mesh.points
    a, b = np.tanh(15 * (p[:, 0] - 0.3)), np.tanh(15 * (p[:, 1] - 0.7))
    both = from_field(p, mesh.triangles, np.stack([a, b], axis=1), target=1000)
    only_a = from_field(p, mesh.triangles, a, target=1000)
    # near the x-front the x-direction is fine, near the y-front the y-direction is
    i = np.argmin(np.abs(p[:, 0] - 0.3) + np.abs(p[:, 1] - 0.2))
    j = np.argmin(np.abs(p[:, 1] - 0.7) + np.abs(p[:, 0] - 0.8))
    assert both.tensors[i, 0, 0] > 10 * both.tensors[i, 1, 1]
    assert both.tensors[j, 1, 1] > 3 * both.tensors[j, 0, 0]
    assert only_a.tensors[j, 1, 1] < 2 * only_a.tensors[j, 0, 0]


def test_goal_weights_scale_the_metric_by_w_to_the_p_over_p_plus_1(square):
    """On x^2 + y^2 (Hessian 2I everywhere, recovered exactly) the L^p metric of w|H| is
    isotropic with density sqrt(det M) proportional to w^(p/(p+1)); peak weights are
    (|v| / max|v|)^power of the first field."""
    _, mesh = square
    p = mesh.points
    u = p[:, 0] ** 2 + p[:, 1] ** 2
    w = am.peak_weights(np.stack([1.0 + p[:, 0] + p[:, 1], u], axis=1), 2.0)
    assert np.allclose(w, ((1.0 + p[:, 0] + p[:, 1]) / 3.0) ** 2, rtol=1e-12) and w.max() == 1.0
    assert np.array_equal(am.peak_weights(-u, 0.0), np.ones(len(u)))
    for norm in (1.0, 2.0):
        plain = from_field(p, mesh.triangles, u, target=800, norm=norm)
        aimed = from_field(p, mesh.triangles, u, target=800, norm=norm, weights=w)
        ratio = np.sqrt(np.linalg.det(aimed.tensors) / np.linalg.det(plain.tensors))
        expected = w ** (norm / (norm + 1.0))
        assert np.allclose(ratio / ratio[0], expected / expected[0], rtol=1e-6)
        lo, hi = eig_bounds(aimed.tensors)
        assert np.allclose(lo, hi, rtol=1e-6)
    with pytest.raises(MetricError, match="weights must have shape"):
        from_field(p, mesh.triangles, u, target=800, weights=w[:5])
    with pytest.raises(MetricError, match="weights must be finite"):
        from_field(p, mesh.triangles, u, target=800, weights=-w)
    for bad in (-1.0, math.inf, True):
        with pytest.raises(MetricError, match="power"):
            am.peak_weights(u, bad)
    with pytest.raises(MetricError, match="zero everywhere"):
        am.peak_weights(0.0 * u)


def test_bad_input_raises_metric_errors(square):
    _, mesh = square
    p, t = mesh.points, mesh.triangles
    u = p[:, 0] ** 2
    with pytest.raises(MetricError, match="values must have shape"):
        from_field(p, t, u[:10], target=100)
    bad = u.copy()
    bad[3] = np.inf
    with pytest.raises(MetricError, match="node 3"):
        from_field(p, t, bad, target=100)
    with pytest.raises(MetricError, match="at least 6 nodes"):
        from_field(p[:3], np.array([[0, 1, 2]]), u[:3], target=100)
    for kwargs, what in [(dict(target=0), "target"), (dict(target=math.nan), "target"),
                         (dict(target=100, norm=0), "norm"), (dict(target=100, max_ratio=0.5), "max_ratio"),
                         (dict(target=100, h_min=0.2, h_max=0.1), "h_min")]:
        with pytest.raises(MetricError, match=what):
            from_field(p, t, u, **kwargs)
    with pytest.raises(MetricError, match="tensors must have shape"):
        NodalMetric(p, t, np.eye(2)[None])


FIELDS = {
    "front": lambda p: np.tanh(12 * (p[:, 1] - 0.5 - 0.2 * np.sin(2 * np.pi * p[:, 0]))),
    "bump": lambda p: np.exp(-((p[:, 0] - 0.4) ** 2 + (p[:, 1] - 0.6) ** 2) / 0.02),
    "quadratic": lambda p: p[:, 0] ** 2 + 0.1 * p[:, 1] ** 2,
}


@pytest.mark.parametrize("name,order,target", [("front", 3, 1500), ("bump", 3, 1500),
                                               ("quadratic", 3, 2500), ("front", 6, 1500)])
def test_from_field_target_counts_within_10_percent(square, name, order, target):
    domain, mesh = square
    pts, tri = (mesh.points, mesh.triangles) if order == 3 else mesh.to_tria6()
    nm = from_field(pts, tri, FIELDS[name](pts), target=target)
    adapted = verified(domain, nm)
    assert abs(adapted.n_triangles / target - 1) <= 0.10, (adapted.n_triangles, target)
