"""Mesh regions (issue 14): a finer size on chosen curves and points, graded back to the base
size by the gradation bound, not faded linearly across the domain."""
import math

import numpy as np
import pytest

import anisomesh
from anisomesh import metric as am
from anisomesh.errors import MetricError
from anisomesh.geometry import CircularArc, Segment
from anisomesh.metric import tensors as T

EDGE = Segment((0.0, 0.0), (10.0, 0.0))


def sizes(metric, pts):
    h1, h2, _ = T.tensor_to_sizes(metric(np.asarray(pts, float)))
    assert np.allclose(h1, h2)
    return h1


def test_size_on_the_curve_and_points_grows_by_the_bound():
    m = am.region([EDGE], 0.5, points=[(5.0, 5.0)])
    pts = [[5.0, 0.0], [2.0, 1.0], [5.0, 5.0], [5.0, 3.0], [12.0, 0.0]]
    d = np.array([0.0, 1.0, 0.0, 2.0, 2.0])
    assert np.allclose(sizes(m, pts), 0.5 + math.log(1.3) * d)
    slow = am.region([EDGE], 0.5, growth=1.1)
    assert sizes(slow, [[5.0, 4.0]])[0] == pytest.approx(0.5 + math.log(1.1) * 4.0)
    assert sizes(am.region([], 0.2, points=[(0.0, 0.0)]), [[3.0, 4.0]])[0] == pytest.approx(0.2 + 5 * math.log(1.3))


def test_the_base_rules_beyond_the_handover_distance():
    base = am.constant(4.0, 4.0)
    m = am.intersect(base, am.region([EDGE], 0.5))
    handover = (4.0 - 0.5) / math.log(1.3)
    far = np.array([[5.0, handover + 0.01], [5.0, 40.0], [-handover - 1.0, 0.0]])
    assert np.allclose(m(far), base(far), rtol=1e-12)
    near = np.array([[5.0, 0.5 * handover]])
    assert sizes(m, near)[0] == pytest.approx(0.5 + math.log(1.3) * 0.5 * handover)


@pytest.mark.parametrize("args, kwargs, match", [
    (([EDGE], 0.0), {}, "h must be"),
    (([EDGE], float("nan")), {}, "h must be"),
    (([EDGE], 0.5), dict(growth=0.9), "growth factor"),
    (([], 0.5), {}, "at least one curve or point"),
    (([], 0.5), dict(points=[(0.0, float("inf"))]), "finite"),
])
def test_bad_values_are_named(args, kwargs, match):
    with pytest.raises(MetricError, match=match):
        am.region(*args, **kwargs)


def test_region_on_an_edge_refines_it_and_grades_back():
    outer = [EDGE, Segment((10, 0), (10, 10)), Segment((10, 10), (0, 10)), Segment((0, 10), (0, 0))]
    hole = CircularArc((5.0, 6.0), 1.0, 0.0, 2 * math.pi)
    domain = anisomesh.Domain(outer + [hole])
    base = am.constant(1.0, 1.0)
    mesh = anisomesh.generate(domain, am.intersect(base, am.region([EDGE], 0.1, points=[(5.0, 6.0)])))
    report = anisomesh.verify(mesh, domain, mesh.metric)
    assert report.ok, report.failures
    P = mesh.points
    along = np.sort(P[np.abs(P[:, 1]) < 1e-12, 0])
    assert 0.07 < np.diff(along).mean() < 0.14                  # the region's size on the edge
    top = np.sort(P[np.abs(P[:, 1] - 10.0) < 1e-12, 0])
    assert np.diff(top).mean() > 0.7                            # the base size far from it
    assert mesh.n_triangles < 0.25 * (100.0 - math.pi) / (math.sqrt(3) / 4 * 0.1 ** 2)
