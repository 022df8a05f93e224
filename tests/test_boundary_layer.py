"""The boundary layer stays a layer (issue 14): thin growing cells in the layer, the base
metric beyond it, the gradation bound's growth between."""
import math

import numpy as np
import pytest

import anisomesh
from anisomesh import metric as am
from anisomesh.errors import MetricError
from anisomesh.geometry import CircularArc, Segment
from anisomesh.metric import tensors as T

HOLE = CircularArc((200.0, 100.0), 25.0, 0.0, 2.0 * math.pi)


def ring(distances, n=64):
    """Points at ``distances`` from HOLE, on rays spread around it."""
    ang = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    r = 25.0 + np.repeat(np.asarray(distances, float), n)
    a = np.tile(ang, len(distances))
    return np.column_stack([200.0 + r * np.cos(a), 100.0 + r * np.sin(a)]), r - 25.0


def test_intersection_with_a_base_is_the_base_beyond_the_layer_and_its_transition():
    base = am.constant(8.0, 8.0)
    bl = am.boundary_layer([HOLE], h_normal=0.5, h_tangent=1.5, growth=1.12)
    assert bl.thickness == pytest.approx(1.0 / 0.12)
    handover = bl.thickness + (8.0 - 1.5) / math.log(1.3)   # grown size reaches 8 there
    pts, _ = ring([handover + 0.01, 60.0, 150.0])
    assert np.allclose(am.intersect(base, bl)(pts), base(pts), rtol=1e-12)
    # in the layer the layer rules: radial size h_normal + 0.12 d, tangential 1.5
    pts, d = ring([0.0, 2.0, 5.0, 8.0])
    h1, h2, _ = T.tensor_to_sizes(am.intersect(base, bl)(pts))
    assert np.allclose(np.minimum(h1, h2), 0.5 + 0.12 * d, rtol=1e-9)
    assert np.allclose(np.maximum(h1, h2), 1.5, rtol=1e-9)


def test_sizes_grow_continuously_from_the_layer_edge_at_the_gradation_rate():
    bl = am.boundary_layer([HOLE], h_normal=0.5, h_tangent=1.5, growth=1.12, gradation=1.5)
    pts, d = ring(np.linspace(0.0, 40.0, 401), n=1)
    h1, h2, _ = T.tensor_to_sizes(bl(pts))
    small, large = np.minimum(h1, h2), np.maximum(h1, h2)
    slope = np.diff(small) / np.diff(d)
    assert slope.max() <= math.log(1.5) + 1e-9     # never faster than the bound
    assert np.all(np.diff(large) >= -1e-12)         # no size shrinks away from the curve
    beyond = d > bl.thickness
    assert np.allclose(small[beyond], 1.5 + math.log(1.5) * (d[beyond] - bl.thickness))


def test_a_given_thickness_keeps_the_layer_thin_up_to_it_then_grows_its_edge_tensor():
    bl = am.boundary_layer([HOLE], h_normal=0.5, h_tangent=4.0, growth=1.1, thickness=5.0)
    pts, d = ring([0.0, 4.9, 5.0, 10.0], n=8)
    h1, h2, _ = T.tensor_to_sizes(bl(pts))
    small, large = np.minimum(h1, h2), np.maximum(h1, h2)
    edge = 0.5 + 0.1 * 5.0                                    # normal size at the thickness
    factor = np.where(d > 5.0, 1.0 + math.log(1.3) * (d - 5.0) / edge, 1.0)
    assert np.allclose(small, np.minimum(0.5 + 0.1 * d, edge) * factor)
    assert np.allclose(large, 4.0 * factor)


@pytest.mark.parametrize("kwargs, match", [
    (dict(h_normal=0.5, h_tangent=1.5, growth=1.0), "growth 1"),
    (dict(h_normal=0.5, h_tangent=1.5, growth=1.2, thickness=-1.0), "thickness"),
    (dict(h_normal=0.5, h_tangent=1.5, growth=1.2, thickness=float("nan")), "thickness"),
    (dict(h_normal=0.5, h_tangent=1.5, growth=1.2, gradation=1.0), "gradation"),
    (dict(h_normal=0.0, h_tangent=1.5, growth=1.2), "h_normal"),
    (dict(h_normal=0.5, h_tangent=math.inf, growth=1.2), "h_tangent"),
])
def test_bad_layer_values_name_the_value(kwargs, match):
    with pytest.raises(MetricError, match=match):
        am.boundary_layer([HOLE], **kwargs)


def test_growth_one_with_a_thickness_is_a_constant_layer():
    bl = am.boundary_layer([HOLE], h_normal=0.5, h_tangent=1.5, growth=1.0, thickness=3.0)
    pts, d = ring([1.0, 2.9], n=8)
    h1, h2, _ = T.tensor_to_sizes(bl(pts))
    assert np.allclose(np.minimum(h1, h2), 0.5) and np.allclose(np.maximum(h1, h2), 1.5)


def test_plate_with_a_hole_meshes_the_layer_and_the_base_elsewhere():
    """Issue 14's case: 400 x 200 plate, base size 8, a layer on the central hole (first layer
    0.5, growth 1.12, tangential 1.5).  With the layer's far field at 1.5 it made 80,998
    triangles; the layer alone asks for a few thousand."""
    outer = [Segment((0, 0), (400, 0)), Segment((400, 0), (400, 200)), Segment((400, 200), (0, 200)),
             Segment((0, 200), (0, 0))]
    domain = anisomesh.Domain(outer + [HOLE])
    m = am.intersect(am.constant(8.0, 8.0), am.boundary_layer([HOLE], h_normal=0.5, h_tangent=1.5, growth=1.12))
    mesh = anisomesh.generate(domain, m)
    assert 2000 < mesh.n_triangles < 10000
    report = anisomesh.verify(mesh, domain, mesh.metric)
    assert report.ok, report.failures
    # the layer's cells are there: nodes next to the hole, 0.5 apart across it
    P = mesh.points
    r = np.hypot(P[:, 0] - 200.0, P[:, 1] - 100.0) - 25.0
    first = r[(r > 1e-6) & (r < 2.0)]
    assert first.size and first.min() < 0.75
