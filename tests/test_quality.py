"""The metric angle measure shared by the engine, the FreeCAD object and the benchmark."""
import math

import numpy as np

import anisomesh
from anisomesh import metric as am
from anisomesh.geometry import Segment
from anisomesh.quality import triangle_metric_angles


def test_equilateral_in_its_own_metric_is_sixty_degrees():
    P = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, math.sqrt(3) / 2]])
    M = np.tile(np.eye(2), (3, 1, 1))
    assert np.allclose(triangle_metric_angles(P, [[0, 1, 2]], M), 60.0)


def test_the_worst_of_the_three_vertex_metrics_counts():
    """A right isosceles triangle: 45 degrees in the identity; stretching x at one vertex
    only makes that vertex's measure the smallest, and the result follows it."""
    P = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    M = np.tile(np.eye(2), (3, 1, 1))
    assert np.allclose(triangle_metric_angles(P, [[0, 1, 2]], M), 45.0)
    M[2] = np.diag([100.0, 1.0])          # in M[2] the x leg is 10 long, the y leg 1
    expected = math.degrees(math.atan(1.0 / 10.0))
    assert np.allclose(triangle_metric_angles(P, [[0, 1, 2]], M), expected)


def test_matches_the_verifier_on_an_anisotropic_mesh():
    d = anisomesh.Domain([Segment((0, 0), (1, 0)), Segment((1, 0), (1, 1)), Segment((1, 1), (0, 1)),
                          Segment((0, 1), (0, 0))])
    mesh = anisomesh.generate(d, am.constant(0.2, 0.04, 0.5))
    report = anisomesh.verify(mesh, d, mesh.metric)
    ours = triangle_metric_angles(mesh.points, mesh.triangles, mesh.metric(mesh.points))
    assert report.ok
    assert ours.min() >= 20.0 - 1e-9
    assert math.isclose(ours.min(), report.figures["angle_min"], rel_tol=1e-9, abs_tol=1e-9)
