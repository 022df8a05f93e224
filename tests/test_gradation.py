"""Tests of the gradation (anisomesh.metric.gradation): the sweeps on graded (non-uniform)
grid lines, the line placement (anisomesh.metric.lines), what the graded field guarantees
(the growth bound on the grid's edges and between random points, never coarser than the
input, a constant left alone) and a 1e-7 boundary layer in proportion to its mesh."""
import os
import sys
import time
import tracemalloc

import numpy as np
import pytest

from anisomesh import metric as am
from anisomesh.metric import gradation as G
from anisomesh.metric import tensors as T
from anisomesh.metric.lines import graded_lines

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from issue12_cases import wall_layer  # noqa: E402


def rotating_spike(x, y):
    """Anisotropic sizes jumping around a small disk, turning with the angle about it: the
    sweeps change many lines, in chains, for several passes."""
    r = np.hypot(x - 0.4, y - 0.55)
    h1 = np.where(r < 0.08, 0.01, 0.3)
    return h1, np.minimum(0.3, h1 * 8.0), np.arctan2(y - 0.55, x - 0.4)


def shock(x, y):
    """The ``shock`` example's sizes: 0.005 across a curved front, 0.1 along it."""
    phi_y = -0.5 * np.pi * np.cos(2 * np.pi * y)
    d = np.abs(x - 0.5 - 0.25 * np.sin(2 * np.pi * y)) / np.hypot(1, phi_y)
    return 0.1, 0.005 * 20 ** np.minimum(d / 0.25, 1), np.arctan2(phi_y, 1) + np.pi / 2


def grid(nx, ny, w=1.3, h=1.0):
    """Tensors of ``rotating_spike`` on lines that are not evenly spaced."""
    xs = w * np.linspace(0.0, 1.0, nx) ** 1.5
    ys = h * np.sin(np.linspace(0.0, 0.5 * np.pi, ny))
    X, Y = np.meshgrid(xs, ys)
    M = T.sizes_to_tensor(*rotating_spike(X, Y))
    abc = [M[..., 0, 0].copy(), M[..., 0, 1].copy(), M[..., 1, 1].copy()]
    return abc, xs, ys


def plain_pass(A, B, C, xs, ys, log_beta, keep_directions):
    """One pass relaxing every line of every sweep in turn (the reference), in place; returns
    the number of lines updated."""
    ny, nx = A.shape
    changed = 0
    for di, dj in G._OFFSETS:
        if dj:
            tr = slice(max(0, -di), ny - max(0, di))
            sr = slice(max(0, di), ny - max(0, -di))
            cols = range(1, nx) if dj < 0 else range(nx - 2, -1, -1)
            steps = [((tr, k), (sr, k + dj), xs[k] - xs[k + dj], ys[tr] - ys[sr] if di else 0.0)
                     for k in cols]
        else:
            steps = [(k, k + di, 0.0, ys[k] - ys[k + di])
                     for k in (range(1, ny) if di < 0 else range(ny - 2, -1, -1))]
        for t, s, vx, vy in steps:
            line = [X[t].copy() for X in (A, B, C)]
            source = [X[s] for X in (A, B, C)]
            if G._relax(*line, *source, vx, vy, log_beta, keep_directions) is not None:
                A[t], B[t], C[t] = line
                changed += 1
    return changed


@pytest.mark.parametrize("keep_directions", [False, True])
@pytest.mark.parametrize("nx, ny", [(41, 31), (160, 6)])
def test_sweeps_match_plain_sweeps(nx, ny, keep_directions):
    """Same tensors and the same number of line updates after every pass."""
    (A, B, C), xs, ys = grid(nx, ny)
    ref = [X.copy() for X in (A, B, C)]
    log_beta = np.log(1.3)
    sweeps = G._Sweeps(A, B, C, xs, ys, log_beta, keep_directions)
    for passes in range(1, 21):   # noqa: B007 (read after the loop)
        changed = plain_pass(*ref, xs, ys, log_beta, keep_directions)
        assert sum(sweeps.sweep(di, dj) for di, dj in G._OFFSETS) == changed
        for X, Y, R in zip(sweeps.rows, sweeps.cols, ref):
            np.testing.assert_array_equal(X, R)
            np.testing.assert_array_equal(Y, X.T)
        if not changed:
            break
    assert passes > 3   # the case exercises repeated passes


def test_confirming_pass_relaxes_nothing(monkeypatch):
    """Once a pass changed nothing, a further pass finds no line whose source changed."""
    (A, B, C), xs, ys = grid(80, 60)
    sweeps = G._Sweeps(A, B, C, xs, ys, np.log(1.3), False)
    while sum(sweeps.sweep(di, dj) for di, dj in G._OFFSETS):
        pass
    calls = []
    monkeypatch.setattr(G, "_relax", lambda *args: calls.append(1))
    monkeypatch.setattr(G, "_changes", lambda *args: calls.append(1))
    assert sum(sweeps.sweep(di, dj) for di, dj in G._OFFSETS) == 0
    assert not calls


# ----------------------------------------------------------------------------- lines
def test_lines_of_one_cone_are_geometric():
    """Spacing s0 at t = 0 growing at rate r: about ln(1 + r L / s0) / r lines over length
    L, each gap within the envelope, and the gaps grow by the factor exp(r)."""
    s0, rate, L = 1e-7, np.log(1.3), 1.0
    t = np.linspace(0.0, L, 200)
    s = np.full(len(t), 10.0)
    s[0] = s0
    lines = graded_lines(t, s, rate, 1.0, 10_000)
    expected = np.log1p(rate * L / s0) / rate
    assert abs((len(lines) - 1) - expected) <= 1.0
    gaps = np.diff(lines)
    assert gaps[0] == pytest.approx(s0 * np.expm1(rate) / rate * (expected / np.ceil(expected)), rel=0.05)
    envelope = s0 + rate * lines[:-1]
    assert (gaps <= envelope * np.exp(rate) * 1.000001).all()
    assert lines[0] == 0.0 and lines[-1] == L and (gaps > 0).all()


def test_lines_budget_spreads_evenly():
    t = np.linspace(0.0, 1.0, 50)
    lines = graded_lines(t, np.full(50, 1e-4), 0.0, 1.0, 101)
    assert len(lines) == 101
    np.testing.assert_allclose(np.diff(lines), 0.01, rtol=1e-9)


# ----------------------------------------------------------------------------- guarantees
def _gain(M_to, grown):
    """Largest eigenvalue of ``M_to^-1/2 grown M_to^-1/2``: by how much (squared length)
    ``grown`` asks more than ``M_to`` in some direction."""
    a, b, c = T.split(M_to)
    _, gain = T.intersect_abc(a, b, c, *T.split(grown), return_gain=True)
    return gain


def _grown(M_from, v, beta):
    d = np.sqrt(np.einsum("ni,nij,nj->n", v, M_from, v))
    return M_from / ((1.0 + np.log(beta) * d) ** 2)[:, None, None]


@pytest.fixture(scope="module")
def graded_shock():
    raw = am.from_sizes(shock)
    return raw, am.graded(raw, 1.3, (0.0, 0.0, 1.0, 1.0))


def test_bound_holds_on_every_grid_edge(graded_shock):
    """Along every edge of the 8-neighbour grid, both ways: grow(M_j, x_i - x_j) <= M_i up to
    the change tolerance."""
    _, g = graded_shock
    M = g.grid_tensors()
    X, Y = np.meshgrid(g.xs, g.ys)
    P = np.stack([X, Y], axis=-1)
    ny, nx = g.shape
    worst = 0.0
    for di, dj in G._OFFSETS:
        ti = slice(max(0, -di), ny - max(0, di))
        si = slice(max(0, di), ny - max(0, -di))
        tj = slice(max(0, -dj), nx - max(0, dj))
        sj = slice(max(0, dj), nx - max(0, -dj))
        Mt, Ms = M[ti, tj].reshape(-1, 2, 2), M[si, sj].reshape(-1, 2, 2)
        v = (P[ti, tj] - P[si, sj]).reshape(-1, 2)
        worst = max(worst, float(_gain(Mt, _grown(Ms, v, 1.3)).max()))
    assert worst <= 1.0 + 1.01 * G.CHANGE_RTOL


def test_bound_between_random_points(graded_shock):
    """Between random points the bound holds within stated tolerances:

    - the smallest size is ``ln beta``-Lipschitz: ``h_min(q) <= h_min(p) + ln(beta) |q - p|``
      (each edge bound implies it for the smallest size, and it adds up along grid paths),
      within 10 % for grid paths and interpolation (measured 4.7 %), at any distance;
    - the full tensor bound ``grow(M(p), q - p) <= M(q)`` for points up to half a metric unit
      apart (in ``M(p)``), within 1.6x in squared length (1.26x in length: interpolation
      across cells about a metric unit long; measured 1.55, 99.9 % of pairs below 1.24; the
      uniform grid at the smallest size measured 1.31 and 1.11).  Farther apart the straight-line
      bound of a thin tensor along its long axis is not what a grid gradation computes: it would
      carry the shock's 0.005 width 0.3 along the tangent's straight line, off the curved shock
      (13x there)."""
    _, g = graded_shock
    rng = np.random.default_rng(7)
    p = rng.uniform(0.0, 1.0, (20000, 2))
    step = rng.uniform(0.002, 0.3, len(p))
    angle = rng.uniform(0.0, 2 * np.pi, len(p))
    q = p + step[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
    keep = ((q >= 0.0) & (q <= 1.0)).all(axis=1)
    p, q, step = p[keep], q[keep], step[keep]
    h_p, h_q = (1.0 / np.sqrt(T.eig_bounds(g(x))[1]) for x in (p, q))
    assert (h_q <= 1.1 * (h_p + np.log(1.3) * step)).all()
    # pairs half a metric unit apart or less, in every direction
    M = g(p)
    u = np.column_stack([np.cos(angle[keep]), np.sin(angle[keep])])
    dist = rng.uniform(0.0, 0.5, len(p))
    q = p + (dist / np.sqrt(np.einsum("ni,nij,nj->n", u, M, u)))[:, None] * u
    inside = ((q >= 0.0) & (q <= 1.0)).all(axis=1)
    gain = _gain(g(q[inside]), _grown(M[inside], q[inside] - p[inside], 1.3))
    assert gain.max() < 1.6


def test_never_coarser_than_the_input(graded_shock):
    """At the nodes never coarser; between them, rarely and by little (interpolation)."""
    raw, g = graded_shock
    X, Y = np.meshgrid(g.xs, g.ys)
    nodes = np.column_stack([X.ravel(), Y.ravel()])
    assert (_gain(g(nodes), raw(nodes)) <= 1.0 + 1e-9).all()
    pts = np.random.default_rng(3).uniform(0.0, 1.0, (20000, 2))
    coarser = np.sqrt(_gain(g(pts), raw(pts)))
    assert coarser.max() < 1.3 and np.mean(coarser > 1.01) < 0.05


def test_constant_metric_is_unchanged():
    M0 = T.sizes_to_tensor(0.05, 0.002, 0.4)
    g = am.graded(am.from_sizes(lambda x, y: (0.05, 0.002, 0.4)), 1.3, (0.0, 0.0, 2.0, 1.0))
    pts = np.random.default_rng(5).uniform(-0.5, 2.5, (500, 2))
    np.testing.assert_allclose(g(pts), np.broadcast_to(M0, (500, 2, 2)), rtol=1e-9)
    assert g.passes == 1


def test_budget_makes_the_grid_coarser_not_bigger():
    g = am.graded(am.from_sizes(shock), 1.3, (0.0, 0.0, 1.0, 1.0), max_nodes=2000)
    assert g.shape[0] * g.shape[1] <= 2000 and g.coarsened > 1.0


def test_thin_wall_layer_in_proportion_to_its_mesh():
    """A 1e-7 layer along a wall of the unit square (issue 12 item 3): the uniform grid hit its
    1M-node cap, and the count took 8-9 s and 0.9 GB; now the grid is about 70 x 21, and
    grading and counting take well under a second and a few MB.  The count agrees with the
    analytic integral of the raw metric (the graded one is at least as fine)."""
    domain, raw = wall_layer(1e-7)
    tracemalloc.start()
    try:
        start = time.perf_counter()
        g = am.graded(raw, 1.3, domain.bbox)
        n = am.expected_count(g, domain)
        elapsed = time.perf_counter() - start
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert g.shape[0] * g.shape[1] < 5000
    assert peak < 50e6, peak
    assert elapsed < 10.0   # ~0.3 s on the dev machine
    # h_n(d) = 1e-7 + 0.2 d up to 0.05 (d = 0.25), tangential 0.05
    layer = np.log(0.05 / 1e-7) / 0.2 / 0.05
    analytic = (layer + 0.75 / 0.05 ** 2) / (np.sqrt(3) / 4)
    assert analytic * 0.98 < n < analytic * 1.1
