"""The FEM bench's harness (``bench.fem``) on one coarse problem, with real FreeCAD and CalculiX.

The plate with a hole at one coarse size: anisomesh's mesh object (verified by
``anisomesh.verify`` inside the harness) and, when Debian's gmsh is installed, FreeCAD's Gmsh
mesh object, both solved by CalculiX through the harness's analysis.  The peak von Mises
stress must lie on the hole's edge across the load and within 5% of the bench's reference;
the convergence helpers are checked on numbers with known answers.
"""
from __future__ import annotations

import math
import os

import pytest

from bench.fem.convergence import nodes_for, richardson
from bench.fem.meshers import SETTINGS, gmsh_binary
from bench.fem.problems import problem
from bench.fem.run import solve_once


def _has_gmsh() -> bool:
    try:
        gmsh_binary()
        return True
    except FileNotFoundError:
        return False


def _check_plate_peak(rec: dict) -> None:
    p = problem("plate_hole")
    (cx, cy), _ = p.peak_discs[0]
    x, y = rec["peak_at"]
    assert math.hypot(x - cx, y - cy) == pytest.approx(p.feature_radius, rel=0.02), rec
    assert abs(x - cx) < 0.2 * p.feature_radius, f"peak not across the load: {rec}"
    err = abs(rec["peak"] - p.reference_peak) / p.reference_peak
    assert err < 0.05, f"peak {rec['peak']:.2f} MPa vs reference {p.reference_peak:.2f} MPa"


def test_anisomesh_plate_hole_coarse(out_dir, ccx_binary):
    p = problem("plate_hole")
    rec = solve_once(p, SETTINGS["anisomesh_iso"].make, (14.0,), ccx_binary,
                     os.path.join(out_dir, "fem_bench_anisomesh"))
    assert rec["verified"]["points"] > 300 and rec["verified"]["angle_min"] >= 20.0, rec
    assert 1000 < rec["nodes"] < 4000, rec
    _check_plate_peak(rec)


@pytest.mark.skipif(not _has_gmsh(), reason="no gmsh binary (the FEM bench's Gmsh rows need Debian's gmsh)")
def test_gmsh_plate_hole_coarse(out_dir, ccx_binary):
    rec = solve_once(problem("plate_hole"), SETTINGS["gmsh_uniform"].make, (14.0,), ccx_binary,
                     os.path.join(out_dir, "fem_bench_gmsh"))
    assert 1000 < rec["nodes"] < 4000, rec
    _check_plate_peak(rec)


def test_richardson_recovers_a_second_order_limit():
    r = 2 ** 0.5
    est = richardson([500.0 + 40.0 * (r ** -k) ** 2 for k in range(4)], r)
    assert est["order"] == pytest.approx(2.0) and est["reference"] == pytest.approx(500.0)
    wobbly = richardson([510.0, 505.0, 506.0], r)            # not monotone: no extrapolation
    assert wobbly["order"] is None and wobbly["reference"] == 506.0


def test_nodes_for_interpolates_log_log():
    assert nodes_for([1000, 4000], [0.02, 0.005], 0.01) == {"nodes": 2000, "bound": "="}
    assert nodes_for([1000, 4000], [0.004, 0.001], 0.005)["bound"] == "<="
    assert nodes_for([1000, 4000], [0.03, 0.02], 0.005) == {"nodes": 4000, "bound": ">"}
    # an error that rises again above the target moves the crossing past it
    assert nodes_for([1000, 2000, 4000, 8000], [0.02, 0.004, 0.006, 0.001], 0.005)["nodes"] > 4000
