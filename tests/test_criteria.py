"""The refinement criteria (voronoi/criteria.py) on hand-made triangles."""
import math

import numpy as np

from anisomesh.voronoi import criteria
from anisomesh.voronoi.corners import InputAngle
from anisomesh.voronoi.predicates import metric_angles

I2 = np.eye(2)


def _tri(*pts, M=I2):
    """One triangle: sites (1, 3, 2) and tensors (1, 3, 2, 2)."""
    return np.asarray([pts], dtype=float), np.tile(np.asarray(M, dtype=float), (1, 3, 1, 1))


def test_equilateral_triangle_is_good_and_a_sliver_is_poor():
    h = math.sqrt(3) / 2
    Pt, Mt = _tri((0, 0), (1, 0), (0.5, h))
    assert not criteria.poor(metric_angles(Pt, Mt), math.radians(59.0)).any()
    assert criteria.poor(metric_angles(Pt, Mt), math.radians(60.5)).all()
    Ps, Ms = _tri((0, 0), (1, 0), (0.5, 0.05))
    assert criteria.poor(metric_angles(Ps, Ms), math.radians(20.0)).all()


def test_a_sliver_is_good_in_the_metric_that_stretches_it():
    """Angles are measured by the vertex metrics: a 20:1 flat triangle is equilateral in a
    metric 20 times finer across it."""
    h = math.sqrt(3) / 2 / 20
    Pt, Mt = _tri((0, 0), (1, 0), (0.5, h), M=np.diag([1.0, 400.0]))
    assert not criteria.poor(metric_angles(Pt, Mt), math.radians(59.0)).any()


def test_the_circumcentre_is_wedged_and_a_point_beyond_an_edge_end_is_not():
    """In a constant metric the circumcentre projects on every edge's midpoint, so it lies in
    every wedge, even for an obtuse triangle; a point past the end of an edge does not."""
    Pt, Mt = _tri((0, 0), (1, 0), (0.9, 0.1))          # circumcentre (0.5, -0.4), outside
    assert criteria.wedged(np.array([[0.5, -0.4]]), Pt, Mt).all()
    assert not criteria.wedged(np.array([[1.5, -0.4]]), Pt, Mt).any()


def test_nonlocal_edges_flag_only_an_opposite_site_inside_the_circle():
    P = np.array([[0, 0], [1, 0], [0, 1], [0.9, 0.9], [-3.0, -3.0]], dtype=float)
    M = np.tile(I2, (5, 1, 1))
    q, r2 = np.array([[0.5, 0.5]]), np.array([0.5])
    opp = np.array([[3, 4, -1]])                     # inside, far outside, no neighbour
    got = criteria.nonlocal_edges(q, r2, np.array([True]), opp, P, M)
    assert got.tolist() == [[True, False, False]]
    # a site on the circle (a tie) is not an intruder; no vertex means no test
    on = np.array([[0.5 + math.sqrt(0.5), 0.5]])
    P2 = np.vstack([P, on])
    assert not criteria.nonlocal_edges(q, r2, np.array([True]), np.array([[5, -1, -1]]), P2,
                                       np.tile(I2, (6, 1, 1))).any()
    assert not criteria.nonlocal_edges(q, r2, np.array([False]), opp, P, M).any()


def test_flags_combine_the_tests_and_exemptions_mask_poor_only():
    ok = np.array([True, True, False, True])
    nonlocal_ = np.array([[False] * 3, [True, False, False], [False] * 3, [False] * 3])
    wedged = np.array([True, False, False, True])
    poor = np.array([True, False, True, True])
    exempt = np.array([False, False, False, True])
    r2 = np.array([0.1, 2.0, np.nan, 0.1])
    f = criteria.flags(ok, nonlocal_, wedged, poor, exempt, r2, size_bound=0.9)
    assert f.dtype == np.int16
    assert f.tolist() == [criteria.POOR, criteria.NONLOCAL | criteria.WEDGE | criteria.SIZE,
                          criteria.NO_VERTEX | criteria.POOR, 0]


def test_quality_exempts_the_apex_triangle_of_a_small_input_angle():
    """A 10 degree apex at site 0: the triangle's only poor angle is there, so it is exempt;
    without the input angle it is not."""
    a = math.radians(10.0)
    Pt, Mt = _tri((0, 0), (1, 0), (math.cos(a), math.sin(a)))
    T = np.array([[0, 1, 2]])
    small = [InputAngle(vertex=0, piece_i=0, piece_j=1, curves=(0, 1), region=0, angle=a)]
    poor, exempt = criteria.quality(T, Pt, Mt, math.radians(20.0), small, lambda: np.array([[0, 0, 1]]))
    assert poor.all() and exempt.all()
    poor, exempt = criteria.quality(T, Pt, Mt, math.radians(20.0), [], lambda: 1 / 0)   # not called
    assert poor.all() and not exempt.any()


def test_quality_does_not_exempt_a_triangle_below_the_small_corner_floor():
    """A 40 degree apex (floor asin((sqrt 3/2) sin 20 deg) = 17.2 deg) at 50 degrees asked:
    the isosceles apex triangle (70 degrees at its base) is exempt; one with 15 degrees at
    site 1, opposite the edge joining the two curves (a shell edge), would be exempt by that
    rule but is below the floor, so it stays poor."""
    a = math.radians(40.0)
    small = [InputAngle(vertex=0, piece_i=0, piece_j=1, curves=(0, 1), region=0, angle=a)]
    theta = math.radians(50.0)
    T = np.array([[0, 1, 2]])
    curves = lambda: np.array([[0, 0, 1]])         # noqa: E731
    Pt, Mt = _tri((0, 0), (1, 0), (math.cos(a), math.sin(a)))
    poor, exempt = criteria.quality(T, Pt, Mt, theta, small, curves)
    assert poor.all() and exempt.all()
    b = math.radians(15.0)
    far = math.sin(b) / math.sin(math.pi - a - b)
    Pt, Mt = _tri((0, 0), (1, 0), (far * math.cos(a), far * math.sin(a)))
    poor, exempt = criteria.quality(T, Pt, Mt, theta, small, curves)
    assert poor.all() and not exempt.any()


def test_cause_and_describe_name_the_bits():
    assert criteria.cause(criteria.POOR | criteria.SIZE) == "poor"
    assert criteria.cause(criteria.SIZE) == "size"
    assert criteria.describe(criteria.NO_VERTEX | criteria.NONLOCAL) == ["no Voronoi vertex", "not Delaunay"]
