"""``mesh.metric`` is never coarser than the input, between the gradation grid's nodes included
(``metric.hold``, ``metric.capped``, ``BoundaryLayer.graded_form``)."""
import math

import numpy as np
import pytest

import anisomesh
from anisomesh import metric as am
from anisomesh.geometry import CircularArc, Segment
from anisomesh.metric.capped import SLACK, InputCapped
from anisomesh.metric.hold import _check_points, _coarser_at_centres, hold_to_input
from anisomesh.metric.tensors import intersect_abc, split
from anisomesh.metric.turning import grade_for_domain

SQUARE = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]


def unit_square():
    return anisomesh.Domain([Segment(SQUARE[i], SQUARE[(i + 1) % 4]) for i in range(4)])


def ring_front(fine=0.004, slope=1.4, centre=(0.3, 0.4), radius=0.45):
    """A size that grows linearly off a circle, much faster than the gradation allows: its
    kink lies between grid nodes (campaign seed 8's front)."""
    def sizes(x, y):
        d = np.abs(np.hypot(x - centre[0], y - centre[1]) - radius)
        across = np.minimum(fine + slope * d, 0.05)
        return np.full_like(x, 0.05), across, np.arctan2(y - centre[1], x - centre[0]) + math.pi / 2
    return am.from_sizes(sizes)


def excess(field, source, pts):
    """Largest factor by which a size of ``field`` exceeds ``source``'s, at each point."""
    gain = intersect_abc(*split(field(pts)), *split(source(pts)), return_gain=True)[1]
    return np.sqrt(np.maximum(gain, 0.0))


def random_points(n=40_000, seed=3):
    return np.random.default_rng(seed).uniform(0.0, 1.0, (n, 2))


def test_the_graded_grid_alone_is_coarser_than_the_front_between_its_nodes():
    """What the hold and the cap are for: without them the interpolation misses the kink."""
    raw, dom = ring_front(), unit_square()
    plain = grade_for_domain(raw, 1.3, dom)
    assert excess(plain, raw, random_points()).max() > 1.3


def test_held_and_capped_field_is_never_coarser_than_the_input():
    raw, dom = ring_front(), unit_square()
    field = grade_for_domain(raw, 1.3, dom, input_metric=raw)
    assert isinstance(field, InputCapped)
    assert excess(field, raw, random_points()).max() <= SLACK * (1 + 1e-9)


def test_the_cap_is_the_graded_field_bit_for_bit_where_it_does_not_bind():
    raw, dom = ring_front(), unit_square()
    field = grade_for_domain(raw, 1.3, dom, input_metric=raw)
    pts = random_points(5000)
    binding = excess(field.graded, raw, pts) > SLACK
    assert binding.any() and not binding.all()
    assert np.array_equal(field(pts[~binding]), field.graded(pts[~binding]))


def test_the_hold_screen_finds_the_same_coarse_centres_as_the_exact_test():
    """The first check screens the cell centres by their corners' mean log and the pencil,
    then tests exactly: the same centres as the exact test of every one, on a front whose
    shortfall spans from far below to far above 1 (some centres within rounding of it)."""
    raw, dom = ring_front(fine=0.001, slope=1.0), unit_square()
    grid = am.graded(raw, 1.3, dom.bbox)
    pts, corner = _check_points(grid, dom.regions)
    S = tuple(v / SLACK ** 2 for v in split(raw(pts)))
    exact = np.flatnonzero(intersect_abc(*grid.eval_abc(pts), *S, return_gain=True)[1] > 1.0)
    assert 0 < len(exact) < len(pts) // 2
    assert np.array_equal(_coarser_at_centres(grid, pts, corner, S), exact)
    # just above the threshold: S scaled so that one centre's gain is 1 + 1e-9
    gain = intersect_abc(*grid.eval_abc(pts), *S, return_gain=True)[1]
    k = int(np.argmin(np.abs(gain - 1.0) + (gain < 0.5)))
    S1 = tuple(v * (1.0 + 1e-9) / gain[k] for v in S)
    exact = np.flatnonzero(intersect_abc(*grid.eval_abc(pts), *S1, return_gain=True)[1] > 1.0)
    assert k in exact
    assert np.array_equal(_coarser_at_centres(grid, pts, corner, S1), exact)


def test_hold_only_refines_the_nodes_and_brings_its_check_points_toward_the_input():
    raw, dom = ring_front(fine=0.001, slope=1.0), unit_square()
    grid = am.graded(raw, 1.3, dom.bbox)
    held = hold_to_input(grid, dom.regions)
    assert held is not grid and held.held_nodes > 0
    nodes = np.column_stack([c.ravel() for c in np.meshgrid(grid.xs, grid.ys)])
    # never coarser than the graded grid at its nodes (within rounding)
    assert excess(held, grid, nodes).max() <= 1.0 + 1e-9
    pts, _ = _check_points(grid, dom.regions)
    before, after = excess(grid, raw, pts), excess(held, raw, pts)
    # what the rounds leave (the log-mean of corners turned against a ring front) is the cap's
    assert (before > SLACK).sum() > 20 and (after > SLACK * (1 + 1e-9)).sum() <= held.unheld_points
    assert after.max() < 1.0 + 0.5 * (before.max() - 1.0)


def test_a_field_that_needs_nothing_is_returned_itself():
    raw = am.from_sizes(lambda x, y: (0.05 + 0.02 * x, 0.02 + 0.01 * y, 0.3))
    grid = am.graded(raw, 1.3, (0.0, 0.0, 1.0, 1.0))
    assert hold_to_input(grid) is grid


HOLE = CircularArc((0.5, 0.5), 0.2, 0.0, 2.0 * math.pi)
WALL = Segment((0.1, 0.1), (0.9, 0.35))       # open ends: the layer fans about them


@pytest.mark.parametrize("curve", [HOLE, WALL])
def test_a_layers_graded_form_is_never_coarser_and_grows_at_the_gradation_rate(curve):
    bl = am.boundary_layer([curve], h_normal=1e-3, h_tangent=0.05, growth=1.5)
    form = bl.graded_form(1.3)
    pts = random_points(20_000)
    assert excess(form, bl, pts).max() <= 1.0 + 1e-9
    assert form.growth == pytest.approx(1.0 + math.log(1.3)) and form.fan
    # a slow layer keeps its growth
    assert am.boundary_layer([curve], 1e-3, 0.05, growth=1.1).graded_form(1.3).growth == 1.1


def test_the_fan_bounds_the_tangential_size_about_an_open_end_only():
    bl = am.boundary_layer([WALL], h_normal=1e-3, h_tangent=0.05, growth=1.2)
    form = bl.graded_form(1.3)
    end, mid = np.array([0.1, 0.1]), np.array([0.5, 0.225])
    normal = np.array([-0.25, 0.8]) / math.hypot(0.25, 0.8)
    near_end = end + np.array([-0.01, -0.01])            # beyond the end, on its circle
    at_mid = mid + 0.01 * normal
    h_end = am.tensor_to_sizes(form(near_end[None]))[0][0]
    h_mid = am.tensor_to_sizes(form(at_mid[None]))[0][0]
    assert h_end < 0.5 * am.tensor_to_sizes(bl(near_end[None]))[0][0]
    assert h_mid == pytest.approx(am.tensor_to_sizes(bl(at_mid[None]))[0][0])


def test_a_mesh_of_a_front_and_of_a_layer_asks_for_no_size_over_slack_times_the_inputs():
    dom = unit_square()
    layer = am.intersect(am.boundary_layer([dom.curves[0]], h_normal=2e-4, h_tangent=0.05, growth=1.4),
                         am.constant(0.08, 0.08))
    for raw in (ring_front(fine=0.01, slope=1.0), layer):
        mesh = anisomesh.generate(dom, raw)
        P, T = mesh.points, mesh.triangles
        X = np.concatenate([P, P[T].mean(axis=1)])
        assert excess(mesh.metric, raw, X).max() <= SLACK * (1 + 1e-9)


def test_the_distance_floor_is_a_lower_bound_of_the_distance_to_the_curves():
    from anisomesh.metric.nearest import CurveProjector
    projector = CurveProjector([CircularArc((0.0, 0.0), 1.0, 0.0, 3.0), Segment((2.0, 0.0), (3.0, 1.0))],
                               spacing=1e-3)
    pts = np.random.default_rng(1).uniform(-3.0, 4.0, (20_000, 2))
    exact, floor = projector.project(pts)[0], projector.distance_floor(pts)
    assert np.all(floor <= exact) and np.all(floor >= 0.0)
    # tight near the curves, where the cap needs it
    near = exact < 0.01
    assert near.sum() > 20 and np.all(exact[near] - floor[near] < 1e-3)
