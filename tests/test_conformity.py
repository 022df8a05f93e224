"""Curve-conforming tangential sizes (anisomesh/metric/conformity.py) and their effect on meshes
of boundary layers along tightly curved walls."""
import numpy as np

import anisomesh
from anisomesh import metric as am
from anisomesh.geometry import Bezier, CircularArc, Domain
from anisomesh.metric.conformity import APPLY_ABOVE, LAYER_SAGITTA, SAGITTA, conform_to_curves
from anisomesh.metric.curvature import curvature_of


def _bulge(metric, curve, t):
    """Largest bulge (metric units across) of a unit edge along ``curve`` at parameters t."""
    z = curve.point(t)
    d = curve.derivative(t)
    tan = d / np.hypot(d[:, 0], d[:, 1])[:, None]
    nor = np.column_stack([-tan[:, 1], tan[:, 0]])
    M = metric(z)
    along = np.einsum("ki,kij,kj->k", tan, M, tan)
    across = np.einsum("ki,kij,kj->k", nor, M, nor)
    return curvature_of(curve, t) * np.sqrt(across) / (8.0 * along)


def _layer_disk(radius=0.2, h_normal=1e-3, h_tangent=0.05):
    circle = CircularArc((0.0, 0.0), radius, 0.0, 2 * np.pi)
    base = am.intersect(am.constant(h_tangent, h_tangent),
                        am.boundary_layer([circle], h_normal=h_normal, h_tangent=h_tangent, growth=1.2))
    return circle, base


def test_bound_straightens_unit_edges_and_never_coarsens():
    """A 50:1 layer on a circle of radius 0.2 (unit edges bulging 1.6 layers): conformed, no
    unit edge bulges more than the sagitta asked for anywhere on the circle (its size across
    grows 1.8x four sizes off the wall, 85% a layer by the probe: LAYER_SAGITTA^0.85
    SAGITTA^0.15), and the metric is at least as fine as the base everywhere (Loewner order)
    near the wall and far from it."""
    circle, base = _layer_disk()
    t = np.linspace(0.0, 2 * np.pi, 997)
    assert _bulge(base, circle, t).max() > APPLY_ABOVE
    conformed = conform_to_curves(base, [circle])
    layer = np.log2(1.0 + 0.2 * 4.0)
    assert _bulge(conformed, circle, t).max() <= LAYER_SAGITTA ** layer * SAGITTA ** (1.0 - layer) * 1.05
    rng = np.random.default_rng(3)
    r = 0.2 * np.sqrt(rng.uniform(0, 1, 2000))
    a = rng.uniform(0, 2 * np.pi, 2000)
    pts = np.column_stack([r * np.cos(a), r * np.sin(a)])
    gap = np.linalg.eigvalsh(conformed(pts) - base(pts))[:, 0]
    scale = np.linalg.eigvalsh(base(pts))[:, 1]
    assert np.all(gap >= -1e-9 * scale)


def test_bound_is_local_to_the_wall():
    """Away from the circle the bound grows at the gradation rate: at the centre (0.2 from the
    wall) the conformed metric equals the base one."""
    circle, base = _layer_disk()
    conformed = conform_to_curves(base, [circle])
    centre = np.zeros((1, 2))
    assert np.allclose(conformed(centre), base(centre), rtol=1e-9)


def test_bound_of_a_uniformly_thin_metric_fades_within_rows():
    """A constant 400:1 metric around a hole of radius 0.3: the bound binds where the circle runs
    along the long axis (its top), and, the metric not being a layer, it grows by the gradation
    law counted in sizes across: gone 120 of them away (0.3 above the top), where a bound
    grown in plain length would still ask for 0.12 along x instead of the base's 1."""
    circle = CircularArc((0.0, 0.0), 0.3, 0.0, 2 * np.pi)
    thin = am.constant(1.0, 0.0025)
    conformed = conform_to_curves(thin, [circle])
    assert conformed is not thin
    top, above = np.array([[0.0, 0.3]]), np.array([[0.0, 0.6]])
    assert conformed(top)[0, 0, 0] > 20.0 * thin(top)[0, 0, 0]
    assert np.allclose(conformed(above), thin(above), rtol=1e-9)


def test_a_layer_is_bounded_from_a_smaller_bulge_than_a_uniformly_thin_metric():
    """Unit edges bulging about 0.6 across: a layer on the circle (rows that follow it) gets the
    bound, a constant metric as thin at the circle's top does not."""
    circle, layer = _layer_disk(radius=2.0, h_normal=7.4e-4, h_tangent=0.087)
    t = np.linspace(0.0, 2 * np.pi, 997)
    assert SAGITTA < _bulge(layer, circle, t).max() < APPLY_ABOVE
    assert conform_to_curves(layer, [circle]) is not layer
    thin = am.constant(0.087, 7.4e-4)
    assert SAGITTA < _bulge(thin, circle, t).max() < APPLY_ABOVE
    assert conform_to_curves(thin, [circle]) is thin


def test_metrics_the_refiner_follows_are_returned_untouched():
    """Isotropic sizes, and an anisotropic metric along gentle curves, get no bound: the very
    object comes back (the mesh is then exactly the one made before the bound existed)."""
    circle = CircularArc((0.0, 0.0), 1.0, 0.0, 2 * np.pi)
    iso = am.constant(0.05, 0.05)
    assert conform_to_curves(iso, [circle]) is iso
    bez = Bezier([(0.0, 0.0), (1.0, 0.3), (2.0, -0.3), (3.0, 0.0)])
    thin = am.constant(0.25, 0.025, np.radians(30.0))
    assert conform_to_curves(thin, [bez, circle]) is thin


def test_boundary_layer_on_a_tight_wall_meshes_at_its_count():
    """The layer disk meshed end to end: without the bound the refiner split the circle into
    pieces of a fraction of the tangential size and made 13,850 triangles, 4.3x the expected
    count, in 10 s; with it about its expected count, verified."""
    circle, base = _layer_disk()
    domain = Domain([circle])
    mesh = anisomesh.generate(domain, base)
    ratio = mesh.n_triangles / mesh.stats["expected_triangles"]
    assert ratio < 1.5, ratio
    assert anisomesh.verify(mesh, domain, mesh.metric).ok


def test_a_layer_and_its_bound_project_each_point_once():
    """The bound on a layer's walls projects with the layer's own projector, and a point set
    the layer has just projected (the gradation grid's nodes) is not projected again: one
    projection per evaluation of the conformed metric, read-only, the same feet as a fresh
    projection; other points are projected anew.  The distance floor of points near and far
    from the wall (several sample levels) stays below the distance."""
    from anisomesh.metric import boundary
    from anisomesh.metric.conformity import CurveBound
    from anisomesh.metric.nearest import SHARED_POINTS, CurveProjector

    wall = Bezier([(0.0, 0.0), (0.5, 0.6), (1.0, 0.0)])
    layer = am.boundary_layer([wall], h_normal=1e-5, h_tangent=0.05, growth=1.2)
    base = am.intersect(am.constant(0.05, 0.05), layer)
    conformed = conform_to_curves(base, [wall])
    bound = next(m for m in conformed.metrics if isinstance(m, CurveBound))
    found = [m for m in base.metrics if isinstance(m, boundary.BoundaryLayer)][0]
    projector = found._projector
    assert bound._projector is projector and len(projector._levels) > 2
    calls = []
    inner = projector._locate
    projector._locate = lambda pts: calls.append(len(pts)) or inner(pts)
    rng = np.random.default_rng(5)
    t = rng.uniform(0.0, 1.0, 2 * SHARED_POINTS)
    z, d = wall.point(t), wall.derivative(t)
    normal = np.column_stack([-d[:, 1], d[:, 0]]) / np.hypot(d[:, 0], d[:, 1])[:, None]
    pts = z + (10.0 ** rng.uniform(-7, -1, len(t)))[:, None] * normal
    first = projector.locate(pts)
    kept = projector.locate(pts.copy())             # the same points: the kept projection
    assert calls == [len(pts)] and kept is first and not kept[1].flags.writeable
    fresh = CurveProjector([wall], spacing=projector_spacing(found)).locate(pts)
    assert all(np.array_equal(a, b) for a, b in zip(kept, fresh))
    M = conformed(pts)                              # the layer projects, the bound does not
    assert calls == [len(pts)] * 2 and np.isfinite(M).all()
    conformed(pts + 1e-9)
    assert calls == [len(pts)] * 3
    assert (projector.distance_floor(pts) <= kept[0]).all()


def projector_spacing(layer):
    """The sample spacing a boundary layer builds its projector with."""
    return min(layer.h_tangent, 10.0 * layer.h_normal)
