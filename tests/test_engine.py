"""The engine end to end: every mesh it makes passes the independent verifier."""
from __future__ import annotations

import math

import numpy as np
import pytest

import anisomesh
from anisomesh import metric as am
from anisomesh.errors import Cancelled, MetricError, SiteBudgetError
from anisomesh.geometry import BSpline, Bezier, CircularArc, Domain, EllipticalArc, Segment


def polygon(points):
    pts = [np.asarray(p, dtype=float) for p in points]
    return [Segment(pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts))]


def square(x0=0.0, y0=0.0, x1=1.0, y1=1.0):
    return polygon([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])


def check(mesh, domain, metric=None, min_angle=20.0, count_factor=None):
    """Verify against the metric the mesh was made for (the graded input metric)."""
    from anisomesh.verify import verify
    report = verify(mesh, domain, mesh.metric if metric is None else metric, min_angle=min_angle)
    assert report.ok, str(report)
    if count_factor is not None:
        expected = mesh.stats["expected_triangles"]
        assert mesh.n_triangles <= count_factor * expected, (mesh.n_triangles, expected)
    return report


def test_isotropic_square():
    d = Domain(square())
    m = am.constant(0.1, 0.1)
    mesh = anisomesh.generate(d, m)
    check(mesh, d, count_factor=1.5)
    assert mesh.triangles.dtype == np.int64 and mesh.points.dtype == np.float64


def test_anisotropic_constant_square():
    d = Domain(square())
    m = am.constant(0.2, 0.02, math.radians(30))
    mesh = anisomesh.generate(d, m)
    check(mesh, d, count_factor=1.5)


def test_disk_with_hole_and_internal_curve():
    outer = [CircularArc((0, 0), 1.0, 0.0, 2 * math.pi)]
    hole = [CircularArc((0.3, 0.0), 0.25, 0.0, 2 * math.pi)]
    chain = [Segment((-0.7, -0.2), (-0.3, 0.3)), Segment((-0.3, 0.3), (-0.2, 0.6))]
    d = Domain(outer + hole + chain, points=[(0.0, -0.6)])
    m = am.constant(0.12, 0.06, 0.4)
    mesh = anisomesh.generate(d, m)
    check(mesh, d, count_factor=1.5)
    # the isolated point is a mesh node
    assert np.min(np.hypot(*(mesh.points - [0.0, -0.6]).T)) < 1e-12


@pytest.mark.parametrize("name", ["curves", "uniform_iso", "boundary_layer_hole", "shock"])
def test_reference_cases(name):
    from anisomesh import examples
    d, m = examples.CASES[name]()
    mesh = anisomesh.generate(d, m)
    report = check(mesh, d)
    assert mesh.n_triangles <= 1.5 * mesh.stats["expected_triangles"]
    assert report.figures["angle_min"] >= 20.0 - 1e-9


def test_random_domains():
    """Seeded random star-shaped polygons with a hole and a random metric."""
    rng = np.random.default_rng(12345)
    for _ in range(4):
        n = int(rng.integers(5, 10))
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        rad = rng.uniform(0.7, 1.0, n)
        outer = polygon(np.column_stack([rad * np.cos(ang), rad * np.sin(ang)]))
        curves = outer + [CircularArc(tuple(rng.uniform(-0.15, 0.15, 2)), 0.2, 0.0, 2 * math.pi)]
        d = Domain(curves)
        h1, ratio, th = rng.uniform(0.05, 0.12), rng.uniform(1, 6), rng.uniform(0, np.pi)
        gx, gy = rng.uniform(-0.5, 0.5, 2)
        m = am.from_sizes(lambda x, y: (h1 * (1 + 0.5 * np.abs(gx * x + gy * y)), h1 / ratio + 0 * x, th + 0 * x))
        mesh = anisomesh.generate(d, m)
        check(mesh, d)


def test_deterministic():
    d = Domain(square())
    m = am.from_sizes(lambda x, y: (0.02 + 0.2 * np.abs(x - 0.5), 0.15, 0.0 * x))
    a = anisomesh.generate(d, m)
    b = anisomesh.generate(d, m)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.triangles, b.triangles)


def test_affine_image_of_isotropic_mesh():
    """diag(1, 1e4) on a square is the affine image of an isotropic problem."""
    d = Domain(square())
    h = 0.25
    m = am.constant(h, h / 100.0, 0.0)          # M = diag(1/h^2, 1e4/h^2)
    mesh = anisomesh.generate(d, m)
    check(mesh, d)
    F = np.diag([1.0, 100.0])                   # mapped space: the metric becomes isotropic h
    mapped = anisomesh.Mesh(points=mesh.points @ F.T, triangles=mesh.triangles, regions=mesh.regions,
                            edges=mesh.edges, edge_curve=mesh.edge_curve, edge_params=mesh.edge_params,
                            exempt=mesh.exempt)
    dm = Domain(square(0, 0, 1, 100))
    mapped.curves = dm.curves
    check(mapped, dm, am.constant(h, h))


def test_all_curve_types():
    arc = CircularArc((2.0, 1.0), 1.0, -math.pi / 2, math.pi / 2)     # (2,0) -> (2,2)
    top = Bezier([(2.0, 2.0), (1.5, 2.6), (0.5, 1.6), (0.0, 2.0)])
    left = BSpline([(0.0, 2.0), (-0.3, 1.4), (0.3, 0.6), (0.0, 0.0)], [0, 0, 0, 0.5, 1, 1, 1], 2)
    bottom = Segment((0.0, 0.0), (2.0, 0.0))
    ell = EllipticalArc((1.0, 1.0), 0.4, 0.2, 0.3, 0.0, 2 * math.pi)
    w = np.array([1.0, math.sqrt(0.5), 1.0])
    rat = BSpline([(0.6, 0.3), (0.6, 0.5), (0.8, 0.5)], [0, 0, 0, 1, 1, 1], 2, weights=w)
    d = Domain([bottom, arc, top, left, ell, rat])
    m = am.constant(0.15, 0.08, 0.7)
    mesh = anisomesh.generate(d, m)
    check(mesh, d, count_factor=1.5)
    p6, t6 = mesh.to_tria6()
    assert t6.shape == (mesh.n_triangles, 6)


def test_tria6_midnodes_on_curves():
    d = Domain([CircularArc((0, 0), 1.0, 0.0, 2 * math.pi)])
    m = am.constant(0.3, 0.3)
    mesh = anisomesh.generate(d, m)
    p6, t6 = mesh.to_tria6()
    on = np.abs(np.hypot(p6[:, 0], p6[:, 1]) - 1.0) < 1e-12
    # every curve edge has its mid node on the circle: nodes on the circle = 2 x edges
    assert on.sum() == 2 * len(mesh.edges)


def test_bad_metric_is_reported():
    d = Domain(square())
    def bad(xy):
        return np.tile(np.array([[1.0, 2.0], [2.0, 1.0]]), (len(xy), 1, 1))
    with pytest.raises(MetricError):
        anisomesh.generate(d, bad)


def test_budget_is_checked_before_work():
    d = Domain(square())
    with pytest.raises(SiteBudgetError) as err:
        anisomesh.generate(d, am.constant(0.001, 0.001), max_sites=1000)
    assert err.value.expected > 1e5


def test_cancel():
    d = Domain(square())
    with pytest.raises(Cancelled):
        anisomesh.generate(d, am.constant(0.02, 0.02), progress=lambda f, msg: False)


def test_save_formats(tmp_path):
    d = Domain(square())
    mesh = anisomesh.generate(d, am.constant(0.2, 0.2))
    for suffix in (".npz", ".vtk"):
        path = tmp_path / f"m{suffix}"
        mesh.save(path)
        assert path.stat().st_size > 100
    z = np.load(tmp_path / "m.npz")
    assert np.array_equal(z["triangles"], mesh.triangles)
    meshio = pytest.importorskip("meshio")
    back = meshio.read(tmp_path / "m.vtk")       # our own VTK writer, read by meshio
    assert np.array_equal(back.cells_dict["triangle"], mesh.triangles)
    assert np.allclose(back.points[:, :2], mesh.points)
    mesh.save(tmp_path / "m.msh")
    assert len(meshio.read(tmp_path / "m.msh").cells_dict["triangle"]) == mesh.n_triangles


@pytest.mark.parametrize("degrees", [10.0, 3.0])
def test_small_input_angles_terminate_with_exemptions(degrees):
    a = math.radians(degrees)
    tip = (math.cos(a), math.sin(a))
    d = Domain([Segment((0, 0), (1, 0)), CircularArc((0, 0), 1.0, 0.0, a), Segment(tip, (0, 0))])
    mesh = anisomesh.generate(d, am.constant(0.05, 0.05))
    check(mesh, d)
    assert mesh.stats["exempt_triangles"] > 0 and mesh.exempt.sum() == mesh.stats["exempt_triangles"]


@pytest.mark.parametrize("width, degrees, ratio", [(0.02, 40.0, 5.0), (0.005, 60.0, 20.0), (0.02, 140.0, 5.0)])
def test_hole_corners_small_in_the_metric_on_the_hole_side_terminate(width, degrees, ratio):
    """A slot's right-angled corners are 26 degrees or less *through the hole* in these
    metrics: without shells there, the splits cascaded into the corners (edges of 1e-6,
    then a refused split).  On the domain side they are reflex: the verifier, with its own
    definition of input angles, grants no exemption there (only at the outer square's
    corners, small on the domain side in the stretched metrics)."""
    from anisomesh.voronoi.corners import small_input_angles
    hole = square(0.2, 0.5 - width / 2, 0.8, 0.5 + width / 2)
    d = Domain(square() + hole)
    mesh = anisomesh.generate(d, am.constant(0.107, 0.107 / ratio, math.radians(degrees)))
    check(mesh, d)
    apexes = np.asarray(d.vertices, dtype=float)[[a.vertex for a in small_input_angles(d, mesh.metric)]]
    assert len(apexes) == 0 or (np.abs(apexes - 0.5).max(axis=1) > 0.49).all()   # outer corners only


def test_angle_above_the_proven_bound_stops_at_the_budget_with_the_partial_mesh():
    d = Domain(square())
    with pytest.raises(SiteBudgetError) as err:
        anisomesh.generate(d, am.constant(0.1, 0.1), min_angle=45.0, max_sites=600)
    partial = err.value.mesh
    assert partial is not None and partial.n_triangles > 100


def test_bare_prcg_switch_runs_the_seed_algorithm_without_seeding():
    """seed=False starts from the bare PRCG (no curve or interior seeding), for comparison."""
    d = Domain(square())
    m = am.from_sizes(lambda x, y: (0.05 + 0.2 * np.abs(x - 0.5), 0.1 + 0 * x, 0.3 + 0 * x))
    bare = anisomesh.generate(d, m, seed=False)
    seeded = anisomesh.generate(d, m)
    check(bare, d)
    assert bare.stats["seeded_sites"] == 4          # the corners only
    assert seeded.stats["seeded_sites"] > 10 * bare.stats["seeded_sites"]


def test_verify_stays_the_function_after_importing_its_module():
    import anisomesh.verify  # noqa: F401  (the submodule of the same name)
    assert callable(anisomesh.verify)


def test_no_curve_split_cascade_where_an_anisotropic_front_meets_the_boundary():
    """The tanh front of the benchmark meets the square's sides obliquely with 50:1 sizes;
    violators whose Voronoi vertex lies outside split short curve edges again and again
    unless short edges are left alone (curve edges went down to 0.008 metric units, seven
    halvings).  Two halvings of a unit edge are not a cascade: the optimised seeds leave
    edges of 0.24 there (0.49 with the greedy packing)."""
    from bench.interp import hessian_metric
    from anisomesh.voronoi.predicates import dist2

    domain = Domain(square())
    mesh = anisomesh.generate(domain, hessian_metric("tanh_front", 1500))
    check(mesh, domain)
    P, E = mesh.points, mesh.edges
    M = mesh.metric(P)
    length = np.sqrt(np.maximum(dist2(P[E[:, 0]], P[E[:, 1]], M[E[:, 0]]),
                                dist2(P[E[:, 0]], P[E[:, 1]], M[E[:, 1]])))
    assert length.min() > 0.2


def test_progress_is_reported_within_long_rounds_of_insertions():
    """Without seeding, the first rounds insert thousands of violators each; the progress
    callback (through which the GUI cancels) is called within them, not only between them."""
    domain = Domain(square())
    calls = []
    mesh = anisomesh.generate(domain, am.constant(0.01, 0.01), seed=False,
                              progress=lambda fraction, message: calls.append(message))
    refining = [m for m in calls if m.startswith("refining")]
    assert len(refining) > 2 * mesh.stats["rounds"], (len(refining), mesh.stats["rounds"])


def test_no_seed_in_the_sliver_between_a_circle_and_its_sampling_polygon():
    """The README example without gradation: the interior lattice put a seed 1e-6 inside the
    circular hole, outside the polygon that samples it and 0.83 metric units from both curve
    sites of its edge.  The split of that edge landed next to the seed and could not be made
    star-shaped ("curve edges stay encroached").  Seeds now keep off the curve edges
    themselves (the encroachment guard), not only off their sites.  The metric is bit for bit
    the one of then: a layer thicker than the domain keeps its far field at its tangential size
    0.1 (layers now end at their thickness, issue 14: with the thinner default layer, and no
    gradation, the mesh fails the verifier elsewhere, at the Bezier's 51-degree corner at
    (0, 2), or, with a base of 0.1 x 0.05, by an encroached hole edge: engine matters)."""
    outer = [Segment((0, 0), (2, 0)), CircularArc((2, 1), 1.0, -math.pi / 2, math.pi / 2),
             Bezier([(2, 2), (1.5, 2.6), (0.5, 1.6), (0, 2)]), Segment((0, 2), (0, 0))]
    hole = [CircularArc((1, 1), 0.3, 0.0, 2 * math.pi)]
    d = Domain(outer + hole)
    metric = am.intersect(am.constant(0.2, 0.05, math.radians(30)),
                          am.boundary_layer(hole, h_normal=0.01, h_tangent=0.1, growth=1.3, thickness=10.0))
    mesh = anisomesh.generate(d, metric, gradation=None)
    check(mesh, d)


def test_loop_joined_within_tolerance_verifies():
    """A 2e-8 end gap (below the 1e-7 x diagonal join tolerance) on a loop with an arc: the
    mesh passes verify (nodes on the held curves, area of the closed loop)."""
    gap = 2e-8
    d = Domain([Segment((0, 0), (1, 0)), Segment((1, 0), (1, 1)), CircularArc((0.5, 1.0), 0.5, 0.0, np.pi),
                Segment((0, 1), (0, gap))])
    mesh = anisomesh.generate(d, am.constant(0.1, 0.1))
    check(mesh, d)


def test_a_mesh_with_triangles_below_the_floating_point_floor_is_refused(monkeypatch):
    """generate never returns triangles of area at most DEGENERATE_AREA x size^2 (the
    verifier's degeneracy floor): it raises RefinementError with the mesh instead.  The floor
    is raised here so that an ordinary mesh's smallest triangles fall under it; at the real
    floor the same mesh is returned."""
    from anisomesh import engine
    from anisomesh.errors import RefinementError
    d = Domain(square())
    m = am.constant(0.1, 0.1)
    mesh = anisomesh.generate(d, m)
    P, T = mesh.points, mesh.triangles
    u, v = P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]
    area = 0.5 * np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
    monkeypatch.setattr(engine, "DEGENERATE_AREA", float(np.median(area)) / d.size ** 2)
    with pytest.raises(RefinementError, match="too small for floating point") as err:
        anisomesh.generate(d, m)
    assert err.value.mesh is not None and err.value.mesh.n_triangles == mesh.n_triangles
