"""Tests of the gradation (anisomesh.metric.gradation): the sweeps on graded (non-uniform)
grid lines, the line placement (anisomesh.metric.lines), what the graded field guarantees
(the growth bound on the grid's edges and between random points, never coarser than the
input, a constant left alone) and a 1e-7 boundary layer in proportion to its mesh."""
import inspect
import os
import subprocess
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


def reference_relax(line, source, v, log_beta, keep_directions):
    """Bound ``line`` (three component arrays, in place) by grow(source, v) with the reference
    algebra: the change test on ``D = (1 + CHANGE_RTOL) target - grown`` (not positive
    semidefinite: a change) and ``tensors.intersect_abc`` (or the eigenvector-keeping
    reduction, written out); returns whether something changed."""
    a, b, c = line
    vx, vy = v
    d = np.sqrt(source[0] * vx * vx + 2 * source[1] * vx * vy + source[2] * vy * vy)
    ga, gb, gc = (x / (1.0 + log_beta * d) ** 2 for x in source)
    if keep_directions:
        lmax, lmin, th = T.eig_abc(a, b, c)
        co, si = np.cos(th), np.sin(th)
        q1 = ga * co * co + 2 * gb * co * si + gc * si * si
        q2 = ga * si * si - 2 * gb * co * si + gc * co * co
        change = (q1 > lmax * (1 + G.CHANGE_RTOL)) | (q2 > lmin * (1 + G.CHANGE_RTOL))
        l1, l2 = np.maximum(lmax, q1), np.maximum(lmin, q2)
        new = (l1 * co * co + l2 * si * si, (l1 - l2) * co * si, l1 * si * si + l2 * co * co)
    else:
        f = 1.0 + G.CHANGE_RTOL
        da, db, dc = f * a - ga, f * b - gb, f * c - gc
        change = (np.minimum(da, dc) < 0) | (da * dc < db * db)
        new = T.intersect_abc(a, b, c, ga, gb, gc)
    for x, y in zip(line, new):
        x[change] = y[change]
    return bool(change.any())


def plain_pass(A, B, C, xs, ys, log_beta, keep_directions):
    """One pass relaxing every line of every sweep in turn, in the order of ``_OFFSETS``,
    through the columns for a column offset and the rows otherwise (the reference: no
    skipping, no choice of direction for the diagonals), in place; returns the number of
    line relaxations that changed something."""
    ny, nx = A.shape
    changed = 0
    for di, dj in G._OFFSETS:
        if dj:
            tr = slice(max(0, -di), ny - max(0, di))
            sr = slice(max(0, di), ny - max(0, -di))
            cols = range(1, nx) if dj < 0 else range(nx - 2, -1, -1)
            steps = [((tr, k), (sr, k + dj), (xs[k] - xs[k + dj], ys[tr] - ys[sr] if di else 0.0))
                     for k in cols]
        else:
            steps = [(k, k + di, (0.0, ys[k] - ys[k + di]))
                     for k in (range(1, ny) if di < 0 else range(ny - 2, -1, -1))]
        for t, s, v in steps:
            line = [X[t].copy() for X in (A, B, C)]
            if reference_relax(line, [X[s] for X in (A, B, C)], v, log_beta, keep_directions):
                A[t], B[t], C[t] = line
                changed += 1
    return changed


@pytest.mark.parametrize("keep_directions", [False, True])
@pytest.mark.parametrize("nx, ny", [(41, 31), (25, 41), (160, 6), (12, 90)])
def test_sweeps_match_plain_sweeps(nx, ny, keep_directions):
    """The same tensors (within rounding: another closed form of the intersection) after
    every pass as the plain reference, and the same number of changing line relaxations when
    the diagonals are swept through the columns too (ny >= 1.6 nx; through the rows, pipelined
    in pairs, the changed lines are rows, so only "none" must agree)."""
    (A, B, C), xs, ys = grid(nx, ny)
    ref = [X.copy() for X in (A, B, C)]
    log_beta = np.log(1.3)
    sweeps = G._Sweeps(A, B, C, xs, ys, log_beta, keep_directions)
    diagonal_rows = ny < 1.6 * nx
    assert [offs for offs, _ in sweeps.schedule][4:] == (
        [G._OFFSETS[4:6], G._OFFSETS[6:8]] if diagonal_rows else [(off,) for off in G._OFFSETS[4:]])
    for passes in range(1, 21):   # noqa: B007 (read after the loop)
        changed = plain_pass(*ref, xs, ys, log_beta, keep_directions)
        mine = sweeps.sweep_pass()
        assert mine == changed if not diagonal_rows else bool(mine) == bool(changed)
        for X, R in zip(sweeps.tensors(), ref):
            np.testing.assert_allclose(X, R, rtol=1e-9)
        np.testing.assert_array_equal(sweeps.cols.lines[:, :, 1:-1],
                                      sweeps.rows.lines[:, :, 1:-1].transpose(0, 2, 1))
        if not changed:
            break
    assert passes >= 3   # the case exercises repeated passes
    for lay in (sweeps.rows, sweeps.cols):   # the padding asks nothing and stays zero
        assert not lay.lines[:, :, [0, -1]].any()


def test_diagonals_through_rows_columns_or_pipelined_agree(monkeypatch):
    """A diagonal sweep relaxes each node once, after its source: through the rows, the
    columns, or through the rows pipelined with the next diagonal, the graded field is the
    same (within rounding) and so is the number of passes."""
    (A, B, C), xs, ys = grid(50, 40)
    straight = tuple(((off,), off[1] != 0) for off in G._OFFSETS[:4])
    schedules = {
        "columns": straight + tuple(((off,), True) for off in G._OFFSETS[4:]),
        "rows": straight + tuple(((off,), False) for off in G._OFFSETS[4:]),
        "pipelined": straight + ((G._OFFSETS[4:6], False), (G._OFFSETS[6:8], False)),
    }
    out = {}
    for name, schedule in schedules.items():
        monkeypatch.setattr(G, "_schedule", lambda nx, ny, s=schedule: s)
        sweeps = G._Sweeps(A.copy(), B.copy(), C.copy(), xs, ys, np.log(1.3), False)
        passes = 1
        while sweeps.sweep_pass():
            passes += 1
        out[name] = passes, np.stack(sweeps.tensors())
    for name in ("rows", "pipelined"):
        assert out[name][0] == out["columns"][0] > 3
        np.testing.assert_allclose(out[name][1], out["columns"][1], rtol=1e-9)
    assert not np.array_equal(out["columns"][1], np.stack(grid(50, 40)[0]))


def test_confirming_pass_relaxes_nothing(monkeypatch):
    """Once a pass changed nothing, a further pass finds no line whose source changed (the
    numpy path: nothing grown or reduced; both paths: no tick of the clock)."""
    (A, B, C), xs, ys = grid(80, 60)
    for compiled in (False, True):
        sweeps = G._Sweeps(A.copy(), B.copy(), C.copy(), xs, ys, np.log(1.3), False, compiled=compiled)
        while sweeps.sweep_pass():
            pass
        clock = sweeps.clock
        assert sweeps.sweep_pass() == 0 and sweeps.clock == clock > 0
    sweeps = G._Sweeps(A, B, C, xs, ys, np.log(1.3), False, compiled=False)
    while sweeps.sweep_pass():
        pass
    calls = []
    monkeypatch.setattr(G, "_grown", lambda *args: calls.append(1))
    sweeps.reduce = lambda *args: calls.append(1)
    assert sweeps.sweep_pass() == 0
    assert not calls


def _state(sweeps):
    """Everything a pass reads and writes: both layouts' tensors and stamps, and the clock."""
    return [sweeps.clock] + [x.copy() for lay in (sweeps.rows, sweeps.cols)
                             for x in (lay.lines, lay.modified, lay.done)]


@pytest.mark.parametrize("long_line", [1, 10 ** 9])
@pytest.mark.parametrize("nx, ny", [(41, 31), (25, 41), (160, 6), (12, 90)])
def test_compiled_pass_is_the_numpy_pass(monkeypatch, nx, ny, long_line):
    """With numba, a pass is one compiled call (metric.sweep_compiled); it leaves the tensors,
    the stamps, the clock and the count of changed lines exactly as the numpy pass does, pass
    after pass, with the diagonals pipelined through the rows or swept through the columns,
    on short and long lines (the two change tests), and after start_from."""
    pytest.importorskip("numba")
    monkeypatch.setattr(G, "LONG_LINE", long_line)
    (A, B, C), xs, ys = grid(nx, ny)
    log_beta = np.log(1.3)
    pair = [G._Sweeps(A.copy(), B.copy(), C.copy(), xs, ys, log_beta, False, compiled=c) for c in (False, True)]
    assert pair[0].compiled is None and pair[1].compiled is not None
    for restart in (False, True):
        for passes in range(1, 30):   # noqa: B007 (read after the loop)
            counts = [s.sweep_pass() for s in pair]
            assert counts[0] == counts[1]
            for x, y in zip(*(_state(s) for s in pair)):
                np.testing.assert_array_equal(x, y)
            if not counts[0]:
                break
        assert passes >= 3
        if not restart:   # refine a few nodes and grade again from them
            changed = np.random.default_rng(5).choice(nx * ny, 6, replace=False)
            row, col = np.divmod(changed, nx)
            for s in pair:
                s.rows.lines[:, row, col + 1] *= 9.0
                s.cols.lines[:, col, row + 1] *= 9.0
                s.start_from(changed)


def test_graded_without_numba_is_the_same_field():
    """``ANISOMESH_NUMBA=0`` (numba off) grades the ``shock`` field to the same tensors, bit
    for bit, as the default (compiled when numba is there), in fresh processes."""
    code = "\n".join([
        "import hashlib, numpy as np",
        "from anisomesh import accel, metric as am",
        inspect.getsource(shock),
        "g = am.graded(am.from_sizes(shock), 1.3, (0, 0, 1, 1))",
        "print(accel.available(), hashlib.sha1(np.stack(g._log).tobytes()).hexdigest())"])
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = {}
    for flag in ("0", "1"):
        env = dict(os.environ, ANISOMESH_NUMBA=flag, PYTHONPATH=root)
        run = subprocess.run([sys.executable, "-c", code], env=env, cwd=root, capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
        out[flag] = run.stdout.split()
    assert out["0"][0] == "False"
    assert out["0"][1] == out["1"][1]


@pytest.mark.parametrize("nx, ny", [(80, 60), (30, 90)])
def test_sweeps_started_from_refined_nodes_match_a_full_regrade(nx, ny):
    """A converged grid with a few nodes refined (as metric.turning does) grades to the same
    tensors when the first pass relaxes only from those nodes' lines, with fewer relaxations."""
    (A, B, C), xs, ys = grid(nx, ny)
    log_beta = np.log(1.3)
    sweeps = G._Sweeps(A, B, C, xs, ys, log_beta, False)
    while sweeps.sweep_pass():
        pass
    conv = [X.copy() for X in sweeps.tensors()]
    changed = np.random.default_rng(3).choice(nx * ny, 12, replace=False)
    for X in conv:
        X.ravel()[changed] *= 9.0     # sizes a third: a refinement the neighbours must follow
    out = {}
    for start in (False, True):
        s2 = G._Sweeps(*(X.copy() for X in conv), xs, ys, log_beta, False)
        if start:
            s2.start_from(changed)
        first = s2.clock
        s2.sweep_pass()
        relaxed = s2.clock - first
        while s2.sweep_pass():
            pass
        out[start] = relaxed, np.stack(s2.tensors())
    np.testing.assert_array_equal(out[True][1], out[False][1])
    assert not np.array_equal(out[True][1], np.stack(conv))    # the refinement spread
    assert out[True][0] < out[False][0]


def _random_pairs(rng, n):
    """Target and grown tensors (components) from sizes 1e-6..1 with ratios up to 1e4 at
    random angles, the grown ones scaled so that they exceed the targets by up to 20x (in
    squared length) or fall short; some grown tensors are multiples of their target."""
    def tensors():
        h1 = np.exp(rng.uniform(-14, 0, n))
        return T.split(T.sizes_to_tensor(h1, h1 * np.exp(rng.uniform(0, 9, n)), rng.uniform(0, np.pi, n)))
    t, g = tensors(), tensors()
    _, gain = T.intersect_abc(*t, *g, return_gain=True)
    g = [x * np.exp(rng.uniform(-3, 3, n)) / gain for x in g]
    multiple = rng.random(n) < 0.1
    scale = np.exp(rng.uniform(-1, 1, n))
    g = [np.where(multiple, y * scale, x) for x, y in zip(g, t)]
    return np.stack(t)[:, None], np.stack(g)[:, None]


@pytest.mark.parametrize("long_line", [1, 10 ** 9])
def test_intersect_where_is_the_intersection(monkeypatch, long_line):
    """The closed form used by the sweeps changes exactly the targets that the reference
    change test changes (away from the threshold) and gives intersect_abc's result there,
    within 1e-9 of the tensor's size; the others are left bit for bit.  The result is at
    least as fine as both arguments within 1e-8 (intersect_abc's own result: 6e-9 on these
    ill-conditioned pairs).  Both paths: the test first and the closed form on the changing
    nodes (long lines), the closed form on all (short ones)."""
    monkeypatch.setattr(G, "LONG_LINE", long_line)
    rng = np.random.default_rng(11)
    target, grown = _random_pairs(rng, 100_000)
    out = target.copy()
    with np.errstate(all="ignore"):   # as in the sweeps: masked lanes may divide by 0
        change = G._intersect_where(out, grown)[0]
    assert np.isfinite(out).all()
    (ra, rb, rc), gain = T.intersect_abc(*target[:, 0], *grown[:, 0], return_gain=True)
    clear = np.abs(gain - (1 + G.CHANGE_RTOL)) > 1e-6
    np.testing.assert_array_equal(change[clear], (gain > 1 + G.CHANGE_RTOL)[clear])
    assert 0.2 < change.mean() < 0.8
    np.testing.assert_array_equal(out[:, 0, ~change], target[:, 0, ~change])
    scale = np.sqrt(ra * rc)
    for x, r in zip(out[:, 0], (ra, rb, rc)):
        assert (np.abs(x - r)[change] <= 1e-9 * scale[change]).all()
    # never coarser than either argument
    a, b, c = out[:, 0]
    for other in (target, grown):
        _, excess = T.intersect_abc(a, b, c, *other[:, 0], return_gain=True)
        assert excess[change].max() < 1 + 1e-8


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


def worst_edge_gain(g):
    """The largest gain of ``grow(M_j, x_i - x_j)`` over ``M_i`` (squared length) along the
    8-neighbour grid edges of the graded field ``g``, both ways, from its grid tensors."""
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
        worst = max(worst, float(_gain(Mt, _grown(Ms, v, g.beta)).max()))
    return worst


@pytest.fixture(scope="module")
def graded_tanh():
    """interp_tanh_front's metric (the bench case that used to stop at the old 10-pass cap)."""
    from bench.interp import hessian_metric
    return am.graded(hessian_metric("tanh_front", 6000), 1.3, (0.0, 0.0, 1.0, 1.0))


def test_bound_holds_on_every_grid_edge(graded_shock, graded_tanh):
    """Along every edge of the 8-neighbour grid, both ways: grow(M_j, x_i - x_j) <= M_i up to
    the change tolerance, checked on the returned field (not on the sweeps' bookkeeping), for
    a curved shock, a tanh front and a field turning around a spike; each says converged."""
    spike = am.graded(am.from_sizes(rotating_spike), 1.3, (0.0, 0.0, 1.3, 1.0))
    for g in (graded_shock[1], graded_tanh, spike):
        assert g.converged and "not converged" not in g.describe()
        assert g.passes >= 3
        assert worst_edge_gain(g) <= 1.0 + 1.01 * G.CHANGE_RTOL


def test_stopped_sweeps_say_so(graded_tanh):
    """Stopped by ``max_passes`` before a pass changed nothing, the field says it did not
    converge, and the bound indeed fails on some grid edge; the cap far from what the case
    takes."""
    from bench.interp import hessian_metric
    g = am.graded(hessian_metric("tanh_front", 6000), 1.3, (0.0, 0.0, 1.0, 1.0), max_passes=2)
    assert g.passes == 2 and not g.converged and "not converged" in g.describe()
    assert worst_edge_gain(g) > 1.0 + 1.01 * G.CHANGE_RTOL
    assert graded_tanh.passes < G.MAX_PASSES / 3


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


def test_interpolation_hits_the_nodes_and_averages_logs(graded_shock):
    """At the grid nodes the field is the grid tensor (bit for bit: weights 1 and 0), at a
    cell's centre the exp of the mean of its four corners' logs (the corner indexing)."""
    _, g = graded_shock
    M = g.grid_tensors()
    X, Y = np.meshgrid(g.xs, g.ys)
    np.testing.assert_array_equal(g(np.column_stack([X.ravel(), Y.ravel()])), M.reshape(-1, 2, 2))
    rng = np.random.default_rng(2)
    i, j = rng.integers(0, g.shape[0] - 1, 500), rng.integers(0, g.shape[1] - 1, 500)
    centres = np.column_stack([0.5 * (g.xs[j] + g.xs[j + 1]), 0.5 * (g.ys[i] + g.ys[i + 1])])
    logs = T.log_tensor(M)
    mean = 0.25 * (logs[i, j] + logs[i, j + 1] + logs[i + 1, j] + logs[i + 1, j + 1])
    np.testing.assert_allclose(g(centres), T.exp_tensor(mean), rtol=1e-9)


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


def test_a_numba_that_cannot_compile_the_sweeps_leaves_numpy(monkeypatch):
    """When numba is there but fails to compile the pass (a version it does not support), a
    RuntimeWarning says so and the sweeps run in numpy, to the same tensors."""
    pytest.importorskip("numba")
    from anisomesh.metric import sweep_compiled as SC

    def untypable(*args):
        return "a" + 1   # a TypingError at compilation

    monkeypatch.setattr(SC.compiled_pass, "kernel", None)
    monkeypatch.setattr(SC.compiled_pass, "failed", False)
    monkeypatch.setattr(SC.compiled_pass, "source", untypable)
    (A, B, C), xs, ys = grid(30, 20)
    with pytest.warns(RuntimeWarning, match="cannot compile the gradation sweeps"):
        sweeps = G._Sweeps(A.copy(), B.copy(), C.copy(), xs, ys, np.log(1.3), False, compiled=True)
    assert sweeps.compiled is None
    plain = G._Sweeps(A, B, C, xs, ys, np.log(1.3), False, compiled=False)
    while sweeps.sweep_pass() + plain.sweep_pass():
        pass
    np.testing.assert_array_equal(np.stack(sweeps.tensors()), np.stack(plain.tensors()))
    assert SC.compiled_pass() is None   # once failed, not tried again


def test_a_process_compiles_small_grids_from_its_second_grading():
    """In a fresh process a small grid (under COMPILED_MIN_LINES lines) is graded in numpy the
    first time (a one-shot run does not pay numba's start-up) and compiled from the second on
    (the process is meshing repeatedly), to the same tensors; with numba off, numpy always."""
    pytest.importorskip("numba")
    code = "\n".join([
        "import numpy as np",
        "from anisomesh import metric as am",
        "from anisomesh.metric import gradation as G",
        inspect.getsource(shock),
        "runs = [am.graded(am.from_sizes(shock), 1.3, (0, 0, 1, 1)) for _ in range(3)]",
        "assert sum(runs[0].shape) < G.COMPILED_MIN_LINES",
        "same = all(np.array_equal(np.stack(g._log), np.stack(runs[0]._log)) for g in runs)",
        "print(*[g.compiled for g in runs], same)"])
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    for flag, expected in (("1", "False True True True"), ("0", "False False False True")):
        env = dict(os.environ, ANISOMESH_NUMBA=flag, PYTHONPATH=root)
        run = subprocess.run([sys.executable, "-c", code], env=env, cwd=root, capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
        assert run.stdout.split() == expected.split()
