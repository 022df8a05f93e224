"""Smoke test of the benchmark harness (bench/): the error quadrature, the Hessian metric, and
one end-to-end run of the suite on the small ``curves`` case with the peers that are installed.
"""
from __future__ import annotations

import importlib.util
import json
import os
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from bench.interp import (H_MAX, H_MIN, Analytic, abs_clamped, hessian_metric,  # noqa: E402
                          interpolation_error, unit_square_count)


def _grid(n):
    g = np.linspace(0.0, 1.0, n + 1)
    X, Y = np.meshgrid(g, g)
    P = np.stack([X.ravel(), Y.ravel()], axis=1)
    col, row = np.meshgrid(np.arange(n), np.arange(n))
    a = (row * (n + 1) + col).ravel()
    T = np.vstack([np.stack([a, a + 1, a + n + 2], 1), np.stack([a, a + n + 2, a + n + 1], 1)])
    return P, T


def test_interpolation_error_exact_values():
    lin = Analytic("lin", "2x-3y", lambda p: 2 * p[:, 0] - 3 * p[:, 1],
                   lambda p: np.tile([2.0, -3.0], (len(p), 1)), None)
    quad = Analytic("quad", "x^2", lambda p: p[:, 0] ** 2,
                    lambda p: np.stack([2 * p[:, 0], 0 * p[:, 0]], axis=1), None)
    P, T = _grid(8)
    e = interpolation_error(lin, P, T)
    assert e["L2"] < 1e-13 and e["H1"] < 1e-12
    errs = [interpolation_error(quad, *_grid(n)) for n in (8, 16)]
    # x^2 on right triangles of leg h: |e|_1 = h / sqrt(3) exactly; L2 halves twice per halving
    assert errs[0]["H1"] == pytest.approx(1 / 8 / np.sqrt(3), rel=1e-9)
    assert errs[0]["L2"] / errs[1]["L2"] == pytest.approx(4.0, rel=1e-6)
    assert errs[1]["L2xN"] == pytest.approx(errs[1]["L2"] * 17 * 17)


def test_hessian_metric_hits_the_count():
    m = hessian_metric("tanh_front", 3000, n=400)
    assert unit_square_count(m, 400) == pytest.approx(3000, rel=2e-3)
    M = m(np.array([[0.5, 0.5], [0.1, 0.9]]))
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_abs_clamped_matches_eigh():
    """The closed form of the metric ``scale |H|`` (clamped) against ``eigh``: indefinite,
    definite, nearly singular, isotropic and zero Hessians, eigenvalues on both sides of the
    clamps."""
    rng = np.random.default_rng(3)
    lam = rng.choice([-1.0, 1.0], (4000, 2)) * 10.0 ** rng.uniform(-3, 9, (4000, 2))
    lam[:500, 1] = lam[:500, 0]                     # isotropic
    lam[500:600] = 0.0                              # zero
    lam[600:700, 1] = 1e-12 * lam[600:700, 0]       # nearly singular
    th = rng.uniform(0, np.pi, 4000)
    c, s = np.cos(th), np.sin(th)
    R = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    H = np.einsum("nij,nj,nkj->nik", R, lam, R)
    w, V = np.linalg.eigh(H)
    want = np.einsum("nij,nj,nkj->nik", V, np.clip(2.5 * np.abs(w), H_MAX ** -2, H_MIN ** -2), V)
    a, b, cc = abs_clamped(H[:, 0, 0], H[:, 0, 1], H[:, 1, 1], 2.5)
    got = np.stack([np.stack([a, b], -1), np.stack([b, cc], -1)], -2)
    scale = np.abs(want).max(axis=(1, 2))
    assert (np.abs(got - want).max(axis=(1, 2)) <= 1e-9 * scale).all()


PEERS = [m for m, mod in (("bamg", "gmsh"), ("triangle", "triangle"), ("mmg2d", "mmgpy"))
         if importlib.util.find_spec(mod) is not None]


@pytest.mark.skipif(not PEERS, reason="no peer mesher installed (pip install -r bench/requirements.txt)")
def test_suite_runs_on_a_small_case(tmp_path):
    from bench.run import run_suite

    records = run_suite(str(tmp_path), quick=True, cases=["curves"], meshers=PEERS, reps=1, log=lambda s: None)
    assert [r["mesher"] for r in records] == PEERS
    for r in records:
        assert r["ok"], r.get("error")
        assert r["triangles"] > 100 and r["time_s"] > 0 and r["peak_rss_mb"] > 10
        assert 0.0 < r["angle_min"] <= r["angle_p1"] <= 60.0
        assert os.path.exists(tmp_path / r["picture"])
        assert r["deviation_rel"] < 1e-2
    aniso = [r for r in records if r["mesher"] in ("bamg", "mmg2d")]
    for r in aniso:  # the anisotropic peers follow the metric
        assert 0.5 < r["count_ratio"] < 2.0
        assert 0.8 < r["length_mean"] < 1.3
    data = json.loads((tmp_path / "results.json").read_text(encoding="utf-8"))
    assert len(data["records"]) == len(PEERS)
    md = (tmp_path / "results.md").read_text(encoding="utf-8")
    assert "**curves**" in md and all(f"| {m} |" in md for m in PEERS)


def test_accuracy_figures_are_medians_over_runs_and_ratios_use_the_better_peer():
    from bench.accuracy import geometric_mean, ratios
    from bench.interp import median_errors

    runs = [{"nodes": 100, "L2": 1.0, "H1": 2.0, "L2xN": 1.0, "H1xsqrtN": 9.0},
            {"nodes": 102, "L2": 1.1, "H1": 2.1, "L2xN": 1.2, "H1xsqrtN": 9.4},
            {"nodes": 101, "L2": 1.0, "H1": 2.0, "L2xN": 1.1, "H1xsqrtN": 9.2}]
    e = median_errors(runs)
    assert e["H1xsqrtN"] == 9.2 and e["L2xN"] == 1.1 and e["nodes"] == 101
    assert e["H1xsqrtN_range"] == (9.0, 9.4)

    def rec(mesher, l2, h1):
        return {"case": "interp_exp_layer@800", "mesher": mesher, "ok": True,
                "interp": {"L2xN": l2, "H1xsqrtN": h1}}

    rows = ratios([rec("anisomesh", 0.9, 10.0), rec("bamg", 1.0, 8.0), rec("mmg2d", 1.2, 12.5)])
    (r,) = rows
    assert (r["function"], r["count"]) == ("exp_layer", 800)
    assert r["L2xN_ratio"] == pytest.approx(0.9) and r["L2xN_best_peer"] == "bamg"
    assert r["H1xsqrtN_ratio"] == pytest.approx(1.25) and r["H1xsqrtN_best_peer"] == "bamg"
    assert geometric_mean([0.5, 2.0]) == pytest.approx(1.0)
    # the adaptive row is compared with the same peer and with one-shot anisomesh, never a peer itself
    (r,) = ratios([rec("anisomesh", 0.9, 10.0), rec("bamg", 1.0, 8.0), rec("anisomesh-adaptive", 0.5, 4.0)])
    assert r["L2xN_ratio"] == pytest.approx(0.9) and r["L2xN_best_peer"] == "bamg"
    mine = r["adaptive"]["anisomesh-adaptive"]
    assert mine["L2xN_ratio"] == pytest.approx(0.5) and mine["H1xsqrtN_ratio"] == pytest.approx(0.5)
    assert mine["L2xN_vs_oneshot"] == pytest.approx(0.5 / 0.9)


@pytest.mark.skipif(not {"bamg", "mmg2d"} <= set(PEERS),
                    reason="needs the anisotropic peers (pip install -r bench/requirements.txt)")
def test_accuracy_study_runs_on_a_small_count(tmp_path):
    from bench.accuracy import run_study

    rows = run_study(str(tmp_path), counts=[800], functions=["exp_layer"], reps=2, log=lambda s: None)
    (r,) = rows
    assert set(r["figures"]) == {"anisomesh", "bamg", "mmg2d", "anisomesh-adaptive", "anisomesh-adaptive-inf"}
    for e in r["figures"].values():
        lo, hi = e["H1xsqrtN_range"]
        assert 0 < lo <= e["H1xsqrtN"] <= hi and e["nodes"] > 100
    assert 0.5 < r["H1xsqrtN_ratio"] < 2.0 and 0.5 < r["L2xN_ratio"] < 2.0
    md = (tmp_path / "accuracy.md").read_text(encoding="utf-8")
    assert "| exp_layer | 800 |" in md and "Geometric means" in md and "adaptive L2" in md
    assert 0.5 < r["adaptive"]["anisomesh-adaptive"]["L2xN_vs_oneshot"] < 2.0
    data = json.loads((tmp_path / "results.json").read_text(encoding="utf-8"))
    # every run measured: two of each one-shot mesher, one of the (deterministic) adaptive loop
    assert all(len(rec["interp_reps"]) == (1 if rec["mesher"].startswith("anisomesh-adaptive") else 2)
               for rec in data["records"])
