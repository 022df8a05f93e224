"""Invalid input gets a specific anisomesh error up front (issue 12, item 4); valid input at
any supported scale meshes and verifies."""
from __future__ import annotations

import numpy as np
import pytest

import anisomesh
from anisomesh import metric as am
from anisomesh.errors import GeometryError, MetricError, OptionError
from anisomesh.geometry import CircularArc, Domain, Segment


def square(s=1.0):
    p = [(0.0, 0.0), (s, 0.0), (s, s), (0.0, s)]
    return [Segment(p[i], p[(i + 1) % 4]) for i in range(4)]


@pytest.fixture(scope="module")
def unit():
    return Domain(square())


@pytest.mark.parametrize("options, option, match", [
    (dict(h_min=0.0), "h_min", "finite and > 0"),               # was ZeroDivisionError
    (dict(h_max=0.0), "h_max", "finite and > 0"),               # was ZeroDivisionError
    (dict(h_min=-0.1), "h_min", "finite and > 0"),              # was taken as |h_min|
    (dict(h_max=np.inf), "h_max", "finite and > 0"),
    (dict(h_min=np.nan), "h_min", "NaN"),
    (dict(h_min="0.1"), "h_min", "must be a number"),
    (dict(h_min=0.3, h_max=0.1), "h_min", "larger than h_max"),  # was accepted
    (dict(min_angle=np.nan), "min_angle", "NaN"),                # was accepted
    (dict(min_angle=-5.0), "min_angle", r"\[0, 60\)"),           # was accepted
    (dict(min_angle=60.0), "min_angle", r"\[0, 60\)"),           # ran until max_sites
    (dict(min_angle=True), "min_angle", "must be a number"),
    (dict(gradation=0.5), "gradation", ">= 1"),                  # was ignored (constant metric)
    (dict(gradation=np.nan), "gradation", "NaN"),
    (dict(max_sites=0), "max_sites", "integer >= 1"),
    (dict(max_sites=2.5), "max_sites", "integer >= 1"),
    (dict(size_bound=0.0), "size_bound", "finite and > 0"),
    (dict(seed=1), "seed", "True or False"),
    (dict(progress=3), "progress", "callable"),
])
def test_invalid_options_raise_option_error_naming_the_argument(unit, options, option, match):
    with pytest.raises(OptionError, match=match) as info:
        anisomesh.generate(unit, am.constant(0.2, 0.2), **options)
    assert info.value.option == option and option in str(info.value)


def test_boundary_options_are_valid(unit):
    """``h_min == h_max``, ``gradation = 1``, ``min_angle = 0`` and numpy scalars are options."""
    mesh = anisomesh.generate(unit, am.constant(0.2, 0.2), h_min=np.float64(0.25), h_max=0.25,
                              gradation=1.0, min_angle=np.float32(0.0), max_sites=np.int64(1000))
    assert anisomesh.verify(mesh, unit, mesh.metric, min_angle=0.0).ok


def test_metric_must_be_callable(unit):
    with pytest.raises(MetricError, match="callable"):
        anisomesh.generate(unit, np.eye(2))


def test_size_vanishing_between_the_samples_is_refused(unit):
    """``abs(x - a)`` is positive at every sample but zero on the line x = a: the search from
    the smallest samples finds the line and names the expression and a point on it (before,
    the run was accepted and, without gradation, ran out of memory in seeding)."""
    a = 0.123456789
    m = am.from_expressions(f"abs(x - {a})", "0.1")
    for gradation in (1.3, None):
        with pytest.raises(MetricError, match=r"abs\(x - 0.123456789\).*vanishes") as info:
            anisomesh.generate(unit, m, gradation=gradation)
        assert abs(info.value.point[0] - a) < 1e-8 and 0.0 <= info.value.point[1] <= 1.0


def test_size_vanishing_at_a_point_is_refused(unit):
    m = am.from_sizes(lambda x, y: (np.hypot(x - 0.3141, y - 0.2718), 0.1, 0.0), label="cone")
    with pytest.raises(MetricError, match="cone.*vanishes") as info:
        anisomesh.generate(unit, m)
    assert np.hypot(info.value.point[0] - 0.3141, info.value.point[1] - 0.2718) < 1e-8


def test_size_dipping_to_zero_is_meshed_at_h_min(unit):
    """With ``h_min`` the sizes below it are raised to it: the same expression then meshes."""
    m = am.from_expressions("abs(x - 0.123456789)", "0.1")
    mesh = anisomesh.generate(unit, m, h_min=0.02)
    assert anisomesh.verify(mesh, unit, mesh.metric).ok


def test_nan_in_an_expression_names_it_and_the_point(unit):
    m = am.from_expressions("0.1", "0.05 + 0*log(x - 0.5)")
    with pytest.raises(MetricError, match=r"log\(x - 0.5\).*point .*h2=nan") as info:
        anisomesh.generate(unit, m)
    assert info.value.point[0] < 0.5


def test_positive_metric_with_a_resolved_minimum_passes():
    """A smooth positive minimum inside the domain is no error (the search stops there)."""
    d = Domain(square())
    m = am.from_expressions("0.02 + 0.2*((x - 0.4)**2 + (y - 0.6)**2)", "0.08")
    am.check_vanishing(m, np.random.default_rng(0).uniform(0, 1, (100, 2)), d.bbox, 1e-9 * d.size)


def test_a_slow_valley_of_a_positive_minimum_ends_the_search_early():
    """A positive minimum along a circle, the size sloping slowly along it: the compass
    search stops once its steps gain less than ``SEARCH_GAIN`` (before, every start crawled
    along the valley for all ``SEARCH_STEPS`` steps: 201 evaluations here), with no error."""
    from anisomesh.metric.check import SEARCH_STEPS
    m = am.from_expressions("0.002*(1 + 0.05*atan2(y, x)) + 0.5*(x*x + y*y - 0.36)**2", "0.05")
    calls = []

    def counted(p):
        calls.append(len(p))
        return m(p)

    am.check_vanishing(counted, np.random.default_rng(0).uniform(0, 1, (400, 2)), (0, 0, 1, 1), 1e-9)
    assert len(calls) < SEARCH_STEPS / 4


@pytest.mark.parametrize("scale", [1e-20, 1e-6, 1e6, 1e20])
def test_any_supported_scale_meshes_alike(scale):
    """Tolerances are relative: the same shape and metric scaled by 1e-20 .. 1e20 mesh and
    verify (before, segments below 1e-14 in absolute length were 'zero-length')."""
    curves = square(scale) + [CircularArc((0.5 * scale, 0.5 * scale), 0.2 * scale, 0.0, 2 * np.pi)]
    d = Domain(curves)
    mesh = anisomesh.generate(d, am.constant(0.1 * scale, 0.05 * scale, 0.3))
    report = anisomesh.verify(mesh, d, mesh.metric)
    assert report.ok, str(report)
    assert 350 < mesh.n_triangles < 450


@pytest.mark.parametrize("scale, match", [(1e200, "beyond the supported"), (1e-200, "extent .* below")])
def test_scales_outside_floating_point_reach_are_refused(scale, match):
    """1e200 raised scipy's ValueError from the end-point clustering."""
    with pytest.raises(GeometryError, match=match):
        Domain(square(scale))


def test_check_metric_is_scale_free():
    """The positive-definiteness test does not underflow for tensors of sizes 1e-100."""
    M = np.array([[[1.262e202, -8.47e201], [-8.47e201, 3.738e202]]])
    np.testing.assert_array_equal(am.check_metric(M, [[0.0, 0.0]]), M)
    with pytest.raises(MetricError, match="not positive definite"):
        am.check_metric(np.array([[[1e202, 2e202], [2e202, 1e202]]]), [[0.0, 0.0]])


@pytest.mark.parametrize("options, option", [(dict(tol=np.inf), "tol"), (dict(tol=-1.0), "tol"),
                                             (dict(max_turn=np.nan), "max_turn"), (dict(max_turn=np.inf), "max_turn")])
def test_invalid_domain_options(options, option):
    """An infinite tolerance joined every end point; NaN or infinite turning was accepted."""
    with pytest.raises(OptionError) as info:
        Domain(square(), **options)
    assert info.value.option == option
