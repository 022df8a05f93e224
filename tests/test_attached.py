"""Boundary layers evaluated exactly where the gradation grid cannot carry them
(anisomesh.metric.attached; docs/design.md §7.1 item 8)."""
import math

import numpy as np
import pytest

from anisomesh import metric as am
from anisomesh.geometry import Domain, Segment
from anisomesh.metric import count as cm
from anisomesh.metric import tensors as T
from anisomesh.metric.attached import AttachedGraded, attach_exact
from anisomesh.metric.gradation import graded


def rectangle(angle: float):
    """A 1 x 0.5 rectangle turned by ``angle`` about the origin, and its sides."""
    c, s = math.cos(angle), math.sin(angle)
    pts = [(c * x - s * y, s * x + c * y) for x, y in [(0, 0), (1, 0), (1, 0.5), (0, 0.5)]]
    sides = [Segment(pts[i], pts[(i + 1) % 4]) for i in range(4)]
    return Domain(sides), sides


def gain(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """How much finer than ``A`` (squared length) intersecting it with ``B`` makes it."""
    return T.intersect_abc(*T.split(A), *T.split(B), return_gain=True)[1]


def test_the_exact_layer_is_never_coarser_and_grows_at_the_gradation_rate():
    _, sides = rectangle(0.3)
    layer = am.boundary_layer([sides[0]], 1e-3, 0.05, 1.5)
    exact = layer.exact(1.3)
    assert exact.growth == pytest.approx(1.0 + math.log(1.3))
    rng = np.random.default_rng(1)
    pts = rng.uniform(-0.3, 1.2, size=(4000, 2))
    assert gain(exact(pts), layer(pts)).max() <= 1.0 + 1e-9


def test_the_fan_bound_follows_the_circles_about_an_open_end_and_not_a_smooth_joint():
    a, b = Segment((0.0, 0.0), (1.0, 0.0)), Segment((1.0, 0.0), (2.0, 0.0))
    exact = am.boundary_layer([a, b], 1e-3, 0.1, 1.2).exact(1.3)
    # beyond the open end (0, 0) at distance d: h_t <= max(h_n, sqrt(2 d h_n))
    d = np.array([0.002, 0.01, 0.05])
    pts = np.column_stack([-d, np.zeros(3)])
    h1, h2, _ = T.tensor_to_sizes(exact(pts))
    h_n = 1e-3 + 0.2 * d                                   # growth 1.2, below the cap 1 + ln 1.3
    assert np.allclose(np.minimum(h1, h2), h_n, rtol=1e-9)
    assert np.allclose(np.maximum(h1, h2), np.maximum(h_n, np.sqrt(2.0 * d * h_n)), rtol=1e-9)
    # the joint at (1, 0) continues smoothly: no bound there, h_t as asked
    h1, h2, _ = T.tensor_to_sizes(exact(np.array([[1.0, 1e-4], [1.0, 0.0]])))
    assert np.allclose(np.maximum(h1, h2), 0.1, rtol=1e-9)


def test_the_expected_count_of_the_exact_layer_matches_a_fine_quadrature():
    domain, sides = rectangle(0.5)
    metric = am.intersect(am.boundary_layer([sides[0], sides[1]], 1e-3, 0.05, 1.2), am.constant(0.1, 0.1))
    field = AttachedGraded([metric.metrics[0].exact(1.3)], graded(metric, 1.3, domain.bbox))
    brute = cm.metric_area(field, list(domain.regions), 2) / cm.UNIT_TRIANGLE_AREA   # 4-16x slower
    assert am.expected_count(field, domain) == pytest.approx(brute, rel=0.02)


def test_the_layer_is_attached_only_where_the_grid_cannot_carry_it():
    for angle, carried in ((0.0, True), (0.5, False)):
        domain, sides = rectangle(angle)
        metric = am.intersect(am.boundary_layer([sides[0]], 1e-4, 0.05, 1.2), am.constant(0.1, 0.1))
        grid = graded(metric, 1.3, domain.bbox)
        field = attach_exact(metric, grid, 1.3)
        assert (field is None) == carried, angle
    assert attach_exact(am.constant(0.1, 0.1), grid, 1.3) is None
