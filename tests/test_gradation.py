"""Tests of the gradation sweeps (anisomesh.metric.gradation._Sweeps): the skipping of
unchanged lines and the two layouts give the results of plain sweeps."""
import numpy as np
import pytest

from anisomesh.metric import gradation as G
from anisomesh.metric import tensors as T


def rotating_spike(x, y):
    """Anisotropic sizes jumping around a small disk, turning with the angle about it: the
    sweeps change many lines, in chains, for several passes."""
    r = np.hypot(x - 0.4, y - 0.55)
    h1 = np.where(r < 0.08, 0.01, 0.3)
    return h1, np.minimum(0.3, h1 * 8.0), np.arctan2(y - 0.55, x - 0.4)


def grid(nx, ny, w=1.3, h=1.0):
    xs, ys = np.linspace(0.0, w, nx), np.linspace(0.0, h, ny)
    X, Y = np.meshgrid(xs, ys)
    M = T.sizes_to_tensor(*rotating_spike(X, Y))
    abc = [M[..., 0, 0].copy(), M[..., 0, 1].copy(), M[..., 1, 1].copy()]
    return abc, w / (nx - 1), h / (ny - 1)


def plain_pass(A, B, C, hx, hy, log_beta, keep_directions):
    """One pass relaxing every line of every sweep in turn (the reference), in place; returns
    the number of lines updated."""
    ny, nx = A.shape
    changed = 0
    for di, dj in G._OFFSETS:
        vx, vy = -dj * hx, -di * hy
        if dj:
            tr = slice(max(0, -di), ny - max(0, di))
            sr = slice(max(0, di), ny - max(0, -di))
            cols = range(1, nx) if dj < 0 else range(nx - 2, -1, -1)
            steps = [((tr, k), (sr, k + dj)) for k in cols]
        else:
            steps = [(k, k + di) for k in (range(1, ny) if di < 0 else range(ny - 2, -1, -1))]
        for t, s in steps:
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
    (A, B, C), hx, hy = grid(nx, ny)
    ref = [X.copy() for X in (A, B, C)]
    log_beta = np.log(1.3)
    sweeps = G._Sweeps(A, B, C, hx, hy, log_beta, keep_directions)
    for passes in range(1, 21):
        changed = plain_pass(*ref, hx, hy, log_beta, keep_directions)
        assert sum(sweeps.sweep(di, dj) for di, dj in G._OFFSETS) == changed
        for X, Y, R in zip(sweeps.rows, sweeps.cols, ref):
            np.testing.assert_array_equal(X, R)
            np.testing.assert_array_equal(Y, X.T)
        if not changed:
            break
    assert passes > 3   # the case exercises repeated passes


def test_confirming_pass_relaxes_nothing(monkeypatch):
    """Once a pass changed nothing, a further pass finds no line whose source changed."""
    (A, B, C), hx, hy = grid(80, 60)
    sweeps = G._Sweeps(A, B, C, hx, hy, np.log(1.3), False)
    while sum(sweeps.sweep(di, dj) for di, dj in G._OFFSETS):
        pass
    calls = []
    monkeypatch.setattr(G, "_relax", lambda *args: calls.append(1))
    monkeypatch.setattr(G, "_changes", lambda *args: calls.append(1))
    assert sum(sweeps.sweep(di, dj) for di, dj in G._OFFSETS) == 0
    assert not calls
