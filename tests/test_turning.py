"""Tests of the gradation bound along the long directions (anisomesh.metric.turning): a thin
field turning along its oblique long direction breaks the bound on the graded grid and keeps
it after ``bound_turning``; the result is never coarser than the graded field at the nodes,
and a field the grid already bounds comes back unchanged."""
import numpy as np
import pytest

from anisomesh import metric as am
from anisomesh.metric import turning
from anisomesh.metric.tensors import intersect_abc, split


def turning_field(xy):
    """A 40:1 field whose long direction (about 30 degrees off the x axis) turns by 1 rad per
    length unit along x, as campaign seed 170's does."""
    x = xy[:, 0]
    return am.sizes_to_tensor(np.full(len(x), 0.12), np.full(len(x), 0.003), 0.5 + 1.0 * x)


BOX = (0.0, 0.0, 1.0, 0.5)


def _worst_gain(field, scales=turning.SCALES):
    """The largest factor (squared length) by which ``grow(M(y), x - y)`` exceeds ``M(x)``
    over the grid nodes x of ``field`` and the points y along their long directions."""
    G = field.grid_tensors().reshape(-1, 2, 2)
    X, Y = np.meshgrid(field.xs, field.ys)
    P = np.column_stack([X.ravel(), Y.ravel()])
    w, V = np.linalg.eigh(G)
    h1, e1 = 1.0 / np.sqrt(w[:, 0]), V[:, :, 0]
    inside = (P[:, 0] > 0.2) & (P[:, 0] < 0.8) & (P[:, 1] > 0.1) & (P[:, 1] < 0.4)
    worst = 1.0
    for s in scales:
        for sign in (1.0, -1.0):
            y = P + (sign * s * h1)[:, None] * e1
            My = field(y)
            v = P - y
            d = np.sqrt(np.einsum("ni,nij,nj->n", v, My, v))
            C = My / ((1.0 + np.log(field.beta) * d) ** 2)[:, None, None]
            _, gain = intersect_abc(*split(G), *split(C), return_gain=True)
            worst = max(worst, float(gain[inside].max()))
    return worst


@pytest.fixture(scope="module")
def graded_turning():
    return am.graded(turning_field, 1.3, BOX)


def test_grid_gradation_misses_the_turn_and_the_bound_sets_it(graded_turning):
    assert graded_turning.converged
    assert _worst_gain(graded_turning) > 3.0          # the grid's staircase paths carry nothing
    bounded = turning.bound_turning(graded_turning)
    assert isinstance(bounded, turning.TurningBounded) and bounded.turned_nodes > 0
    assert bounded.converged and "turning-bounded" in bounded.describe()
    # the bound holds to its slack and tolerance (and the passes' interpolation between nodes)
    assert _worst_gain(bounded) < turning.SLACK * (1.0 + turning.TOL) * 1.2


def test_never_coarser_than_the_graded_field(graded_turning):
    bounded = turning.bound_turning(graded_turning)
    A = graded_turning.grid_tensors().reshape(-1, 2, 2)
    B = bounded.grid_tensors().reshape(-1, 2, 2)
    # B >= A as quadratic forms: every generalised eigenvalue of B against A is at least 1
    lam = np.linalg.eigvals(np.linalg.solve(A, B)).real
    assert lam.min() > 1.0 - 1e-9
    assert lam.max() > 2.0                            # and the bound refined somewhere


def test_a_field_the_grid_bounds_comes_back_itself():
    # thin, turning, but aligned with the grid axes: the grid's paths carry the bound
    def aligned(xy):
        n = len(xy)
        return am.sizes_to_tensor(np.full(n, 0.1), np.full(n, 0.004), np.zeros(n))

    g = am.graded(aligned, 1.3, BOX)
    assert turning.bound_turning(g) is g


def test_the_screen_keeps_every_node_the_bound_changes(monkeypatch):
    """The screen of _bound_pass (each bound's gain against the node's own tensor) leaves out
    only nodes the intersections would leave alone: without it (a margin that keeps every
    candidate) the result is the same bit for bit, with more nodes intersected (on this field,
    which turns everywhere, half the candidates pass the screen; on shock_fine 2%)."""
    g = am.graded(turning_field, 1.3, BOX)
    intersected = {}
    real = turning.intersect_abc

    def counting(*args, **kwargs):
        intersected[key] = intersected.get(key, 0) + len(args[0])
        return real(*args, **kwargs)

    monkeypatch.setattr(turning, "intersect_abc", counting)
    out = {}
    for key, margin in (("screened", turning.SCREEN_MARGIN), ("all", 1.0)):
        monkeypatch.setattr(turning, "SCREEN_MARGIN", margin)
        out[key] = turning.bound_turning(g).grid_tensors()
    np.testing.assert_array_equal(out["screened"], out["all"])
    assert not np.array_equal(out["all"], g.grid_tensors())      # the bound changed nodes
    assert intersected["all"] > 1.5 * intersected["screened"] > 0   # 2.1x on this field


def test_the_compiled_screen_gives_the_numpy_screens_gains(monkeypatch):
    """With numba, the screen is one compiled call (metric.turning_compiled): its gains are the
    numpy screen's to rounding (a relative 1e-12, far inside SCREEN_MARGIN = 1e-6), at every
    candidate, on a field whose grid lines are graded (the cell searches start at each node);
    and the bound it gives is the numpy-screened one bit for bit."""
    pytest.importorskip("numba")
    from anisomesh.metric.tensors import eig_abc

    g = am.graded(turning_field, 1.3, BOX)
    g.compiled = True
    abc = tuple(v.ravel() for v in split(g.grid_tensors()))
    nodes = turning._candidates(*abc)
    X, Y = np.meshgrid(g.xs, g.ys)
    x = np.column_stack([X.ravel(), Y.ravel()])[nodes]
    t = tuple(v[nodes] for v in abc)
    _, lam_min, theta = eig_abc(*t)
    gains, compiled = {}, turning.compiled_screen
    for mode, screen in (("compiled", compiled), ("numpy", lambda: None)):
        monkeypatch.setattr(turning, "compiled_screen", screen)
        gains[mode] = turning._screen(g, x, *t, lam_min, theta, np.log(1.3), nodes)
    assert len(nodes) > 1000 and (gains["numpy"] > 1.0 + turning.TOL).sum() > 100
    np.testing.assert_allclose(gains["compiled"], gains["numpy"], rtol=1e-12)
    bounded = {}
    for mode, screen in (("compiled", compiled), ("numpy", lambda: None)):
        monkeypatch.setattr(turning, "compiled_screen", screen)
        bounded[mode] = turning.bound_turning(g).grid_tensors()
    np.testing.assert_array_equal(bounded["compiled"], bounded["numpy"])


def test_the_cell_search_from_a_start_is_searchsorted():
    """``turning_compiled._cell_near`` (plain Python here) finds, from any start cell, the cell
    ``Graded.eval_abc`` finds by ``searchsorted``: on graded lines, at the lines themselves,
    between them and at both ends."""
    from anisomesh.metric.turning_compiled import _cell_near

    lines = np.cumsum(np.r_[0.0, np.geomspace(1e-3, 1.0, 40)])
    targets = np.r_[lines, 0.5 * (lines[1:] + lines[:-1]), lines[0], lines[-1]]
    for t in targets:
        want = int(np.clip(np.searchsorted(lines, t, side="right") - 1, 0, len(lines) - 2))
        for start in (0, 7, 20, len(lines) - 2):
            assert _cell_near(lines, t, start) == want


def test_a_numba_that_cannot_compile_the_screen_leaves_numpy(monkeypatch):
    """When numba cannot compile the screen, a RuntimeWarning says so and the numpy screen
    runs, to the same bound."""
    pytest.importorskip("numba")
    from anisomesh.metric import turning_compiled as TC

    def untypable(*args):
        return "a" + 1   # a TypingError at compilation

    g = am.graded(turning_field, 1.3, BOX)
    g.compiled = True
    want = turning.bound_turning(g).grid_tensors()
    monkeypatch.setattr(TC.compiled_screen, "kernel", None)
    monkeypatch.setattr(TC.compiled_screen, "failed", False)
    monkeypatch.setattr(TC.compiled_screen, "source", untypable)
    with pytest.warns(RuntimeWarning, match="cannot compile the turning bound's screen"):
        got = turning.bound_turning(g).grid_tensors()
    np.testing.assert_array_equal(got, want)
    assert TC.compiled_screen() is None   # once failed, not tried again


def test_nodes_near_takes_all_points_only_where_the_point_test_would():
    """A domain that fills its grid's box takes every point without the point test; the
    result is the point test's, there and on a domain with a hole (where it is not all)."""
    from shapely.ops import unary_union

    from anisomesh.geometry import CircularArc, Domain, Segment
    from anisomesh.geometry.arrangement import contains_points
    square = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    walls = [Segment(square[i], square[(i + 1) % 4]) for i in range(4)]
    holed = Domain(walls + [CircularArc((0.5, 0.5), 0.3, 0.0, 2 * np.pi)])
    for domain in (Domain(walls), holed):
        field = am.graded(am.constant(0.02, 0.02), 1.3, domain.bbox)
        X, Y = np.meshgrid(field.xs, field.ys)
        P = np.column_stack([X.ravel(), Y.ravel()])
        margin = 2.0 * float(np.hypot(np.diff(field.xs).max(), np.diff(field.ys).max()))
        near = unary_union(list(domain.regions)).buffer(margin, resolution=2)
        assert np.array_equal(turning.nodes_near(field, domain.regions, P), contains_points(near, P))
    assert not turning.nodes_near(field, holed.regions, P).all()
