"""Fast, seeded subset of the reliability campaign (issue 12; ``campaign/``).

The full campaign is ``python3 -m campaign run --cases 400 --seed 1 --out campaign/results``
(README, "Reliability campaign").  Here: cases of every category that pass today (meshed and
verified within the budgets, or refused with their expected error), the determinism of the
generator and of the meshes, and the classification of the failure kinds.  A failure found
by the full campaign is not listed here as passing: it stays in the README's table until it
is fixed.
"""
from __future__ import annotations

import functools
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from campaign import cases, run  # noqa: E402

#: seeds of the full campaign (seed 1) that pass today in about a second or less each,
#: at least one per category (category = CATEGORIES[seed % 16])
SUBSET = (
    64, 33, 50, 35, 68, 37, 54, 55, 40, 41, 58, 11, 43,   # valid: one or two per category
    108, 92, 188, 12,                                     # budgets (errors; 12: a 1.7e-7 layer over budget)
    61, 45, 46, 78, 47, 63,                               # bad metric, options, geometry
)

#: seeds whose meshes the verifier's exact encroachment test (exact on segments and arcs,
#: merged after the campaign's full run) found encroached while the engine tested 15 sample
#: points per curve edge: a node owned a sliver of a curve edge between the samples.  The
#: engine's exact predicate (voronoi/encroachment.py, issue 13) fixed them all.  Seed 329
#: (boundary_layer) was encroached too once layers ended at their thickness (issue 14), while
#: the engine still sampled.
ENCROACHED = (34, 39, 41, 44, 140, 215, 249, 329)
#: of those, the seeds with exempt triangles at small input angles (14 and 6 degrees in the
#: metric, 46 and 38 in Euclidean terms): the verifier held them to the floor of the
#: Euclidean angle, asin((sqrt 3 / 2) sin(phi / 2)) with phi = 46 and 38 degrees, instead of
#: the metric angle its definition names (docs/design.md section 2.3)
SMALL_CORNER = (140, 215)


@functools.lru_cache(maxsize=None)
def _report(seed: int):
    """The verifier's report on the engine's mesh of campaign case ``seed``."""
    import anisomesh
    case = cases.draw(seed)
    domain, metric, options = cases.build(case)
    mesh = anisomesh.generate(domain, metric, **options)
    return anisomesh.verify(mesh, domain, mesh.metric, min_angle=float(options.get("min_angle", 20.0)))


def test_subset_covers_every_category():
    assert {cases.draw(s).category for s in SUBSET} == set(cases.CATEGORIES)


@pytest.mark.parametrize("seed", SUBSET)
def test_case_passes(seed):
    """The case meshes and verifies within the budgets, or raises its expected error."""
    r = run.execute(seed)
    outcome = run.classify(r)
    assert outcome in ("meshed", "expected_error"), run._line(dict(r, outcome=outcome))


@pytest.mark.parametrize("seed", ENCROACHED)
def test_formerly_encroached_case_is_not_encroached(seed):
    """No node owns part of a curve edge, and the mesh passes every check."""
    report = _report(seed)
    assert "curves.encroached" not in report.counts, str(report)
    assert report.ok, str(report)


@pytest.mark.parametrize("seed", SMALL_CORNER)
def test_case_meets_the_small_corner_floor(seed):
    """Its exempt triangles keep the floor of their corner's angle in the metric."""
    report = _report(seed)
    assert report.figures["exempt"] > 0 and report.figures["exempt_floor_margin"] >= 0, str(report)


def test_draw_is_deterministic():
    for seed in (5, 6, 12, 31):
        a, b = cases.draw(seed), cases.draw(seed)
        assert a.curves == b.curves and a.points == b.points and a.describe() == b.describe()


def test_same_case_gives_a_bit_identical_mesh():
    """In this process and in a fresh, capped one (the campaign's own path)."""
    seed = 33
    first = run.execute(seed)
    assert first["digest"] == run.execute(seed)["digest"]
    again = run.run_isolated(seed)
    assert again["outcome"] == "meshed" and again["digest"] == first["digest"]


def test_a_case_over_its_cpu_limit_is_a_timeout():
    """The child is stopped by its CPU limit (SIGXCPU), not left running or called a crash;
    seed 41 (a boundary layer) needs several CPU seconds."""
    r = run.run_isolated(41, timeout=1.0)
    assert r["outcome"] == "timeout" and r["limit"] == "cpu", r
    assert r["total_s"] < 1.0 * run.WALL_GUARD


def _record(expect=None, **kw):
    r = {"case": {"expect": expect, "ratio": kw.pop("ratio", 1.0), "category": "polygon"}, "seed": 0}
    r.update(kw)
    return r


@pytest.mark.parametrize("record, outcome", [
    (_record(outcome_raw="timeout"), "timeout"),
    (_record(outcome_raw="error", error="ValueError", anisomesh_error=False), "crash"),
    (_record(outcome_raw="error", error="RefinementError", anisomesh_error=True), "refused_valid"),
    (_record("MetricError", outcome_raw="error", error="MetricError", anisomesh_error=True), "expected_error"),
    (_record("GeometryError", outcome_raw="error", error="IntersectionError", anisomesh_error=True), "expected_error"),
    (_record("IntersectionError", outcome_raw="error", error="GeometryError", anisomesh_error=True), "wrong_error"),
    (_record("OptionError", outcome_raw="mesh", verified=True, count_ratio=1.0), "accepted_invalid"),
    (_record(outcome_raw="mesh", verified=False, count_ratio=1.0), "verify_failed"),
    (_record(outcome_raw="mesh", verified=True, count_ratio=2.5, metric_ratio=50.0), "over_count"),
    (_record(outcome_raw="mesh", verified=True, count_ratio=2.5, metric_ratio=500.0), "meshed"),
    (_record(outcome_raw="mesh", verified=True, count_ratio=1.0, mesh_s=31.0), "over_time"),
    (_record(outcome_raw="mesh", verified=True, count_ratio=1.0, mesh_s=31.0, mesh_cpu_s=29.0), "meshed"),
    (_record(outcome_raw="mesh", verified=True, count_ratio=1.0, mesh_s=29.0, mesh_cpu_s=31.0), "over_time"),
    (_record(outcome_raw="mesh", verified=True, count_ratio=1.0, rss_mb=2100.0), "over_memory"),
    (_record(outcome_raw="mesh", verified=True, count_ratio=1.0, metric_excess=1.3), "coarse_metric"),
    (_record(outcome_raw="mesh", verified=True, count_ratio=1.0, metric_excess=1.1), "meshed"),
])
def test_classification(record, outcome):
    assert run.classify(record) == outcome


def test_metric_width_is_twice_the_metric_area_over_the_curve_length():
    """A unit square at h = 0.1: 100 square units of metric area, 40 units of boundary."""
    import anisomesh
    from anisomesh import metric as am
    from anisomesh.geometry import Segment
    pts = [(0, 0), (1, 0), (1, 1), (0, 1)]
    domain = anisomesh.Domain([Segment(pts[i], pts[(i + 1) % 4]) for i in range(4)])
    mesh = anisomesh.generate(domain, am.constant(0.1, 0.1, 0.0))
    width = run.metric_width(mesh, mesh.stats["expected_triangles"])
    assert abs(width - 5.0) < 0.05, width
