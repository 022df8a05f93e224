"""Issue 12 items 1-3: memory and work that follow the mesh, extreme anisotropy, turning fields.

The cases are in ``tests/issue12_cases.py`` (also a command that measures them).
"""
from __future__ import annotations

import os
import sys

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from issue12_cases import wall_layer  # noqa: E402

from anisomesh import metric as am  # noqa: E402
from anisomesh.geometry import CircularArc, Domain, EllipticalArc, Segment  # noqa: E402
from anisomesh.voronoi import seeding  # noqa: E402
from anisomesh.voronoi.triangulation import DualTriangulation, orient_rows  # noqa: E402


def _leaves_and_candidates(domain, metric):
    leaves = np.vstack(seeding._leaves(metric, domain.bbox))
    M = metric(leaves[:, :2])
    return leaves, seeding._lattices(leaves, M, np.ones(len(leaves)))


def test_seeding_a_thin_layer_makes_leaves_in_proportion_to_the_sites():
    """A 1e-6 boundary layer on a unit square: the quadtree used to split its leaves down to
    the layer's thickness along the whole wall (258k leaves, 27 million lattice rows, 2.9 GB
    for 9k candidates); leaves now stop at a few unit cells of metric area."""
    domain, raw = wall_layer(1e-6)
    metric = am.graded(raw, 1.3, domain.bbox)
    leaves, X = _leaves_and_candidates(domain, metric)
    expected = am.expected_count(metric, domain)
    assert len(leaves) < 4 * expected, (len(leaves), expected)
    assert 0.2 * expected < len(X) < 4 * expected


def test_expected_count_memory_does_not_grow_with_its_lattice():
    """The quadrature of a graded 1e-6 layer goes to its 2048-cell lattice (4 million
    points); it is evaluated in chunks, so its allocations stay far below that."""
    import tracemalloc
    domain, raw = wall_layer(1e-6)
    metric = am.graded(raw, 1.3, domain.bbox)
    tracemalloc.start()
    try:
        am.expected_count(metric, domain)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 100e6, peak


def test_lattice_rows_run_along_the_fine_direction():
    """One leaf of a 500:1 metric whose fine direction is y: about 1/(0.866 h1 h2) points,
    made from rows along y (so a few rows, not one per smallest size across the leaf)."""
    h1, h2 = 0.05, 1e-4
    M = am.sizes_to_tensor(h1, h2, 0.0)[None]
    leaf = np.array([[0.5, 0.5, 0.5]])
    X = seeding._lattices(leaf, M, np.ones(1))
    expected = 1.0 / (np.sqrt(3.0) / 2.0 * h1 * h2)
    assert abs(len(X) - expected) < 0.1 * expected
    assert len(np.unique(np.round(X[:, 0], 12))) < 0.01 * len(X)   # few columns of x


def test_add_vertex_splits_a_triangle_or_the_edge_it_lies_on():
    """Sites Qhull leaves out of the initial triangulation go in by splitting."""
    P = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [0.2, 0.2], [0.5, 0.5]])
    M = np.repeat(np.eye(2)[None], len(P), axis=0)
    tri = DualTriangulation(P, M, np.array([[0, 1, 2], [1, 3, 2]]))
    tri.add_vertex(4, 0)          # inside triangle 0
    tri.add_vertex(5, int(tri.vert_tri[3]))   # on the diagonal (1, 2)
    T = tri.T[tri.live_ids()]
    area = orient_rows(P[T[:, 0]], P[T[:, 1]], P[T[:, 2]])
    assert len(T) == 6 and (area > 0).all() and abs(area.sum() - 2.0) < 1e-12
    assert set(T.ravel()) == set(range(6))


def test_projector_coarse_to_fine_finds_the_exact_foot_near_and_far():
    """The projector's coarse levels take far queries (a k-d tree of 20,001 samples took 54 us
    per far query, 45 s for a boundary layer's gradation grid): distances stay exact, on a
    closed circle across its seam (angle 0) and on an open arc past its ends.  The circles are
    elliptical arcs of equal semi-axes, which have no closed-form nearest point: the samples
    and Newton's steps find their feet."""
    from anisomesh.metric.nearest import CurveProjector
    rng = np.random.default_rng(3)
    ang = np.concatenate([rng.uniform(-0.3, 0.3, 300), rng.uniform(0, 2 * np.pi, 300)])
    dist = 10.0 ** rng.uniform(-8, 0.5, 600)
    pts = 1.0 + (0.5 + dist)[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    proj = CurveProjector([EllipticalArc((1.0, 1.0), 0.5, 0.5, 0.0, 0.0, 2 * np.pi)], spacing=1e-5)
    assert len(proj._levels) > 2 and not proj._direct
    d, foot, _, _, _ = proj.locate(pts)
    assert np.allclose(d, dist, rtol=1e-10, atol=1e-15)
    assert np.abs(foot - (1.0 + 0.5 * np.column_stack([np.cos(ang), np.sin(ang)]))).max() < 1e-7   # as the single tree
    # an open arc (angles 0.5..2.5): beyond its ends, the foot is the nearer end
    arc = EllipticalArc((0.0, 0.0), 1.0, 1.0, 0.0, 0.5, 2.5)
    q = 3.0 * np.column_stack([np.cos(ang), np.sin(ang)])
    d = CurveProjector([arc], spacing=1e-5).project(q)[0]
    ends = arc.point(np.array([0.5, 2.5]))
    inside = (ang % (2 * np.pi) >= 0.5) & (ang % (2 * np.pi) <= 2.5)
    brute = np.where(inside, 2.0, np.hypot(*(q[:, None] - ends[None]).transpose(2, 0, 1)).min(axis=1))
    assert np.allclose(d, brute, rtol=1e-10)


def _brute_distance(curves, pts, n=20_001):
    """Distance from ``pts`` to the curves by dense sampling and a local parabola: a reference
    independent of the projector's samples, Newton steps and closed forms."""
    best = np.full(len(pts), np.inf)
    for c in curves:
        t = np.linspace(c.t0, c.t1, n)
        tree = cKDTree(np.asarray(c.point(t)))
        i = tree.query(pts)[1]
        lo, hi = t[np.maximum(i - 1, 0)], t[np.minimum(i + 1, n - 1)]
        for _ in range(50):   # golden-section search on the bracket of the nearest sample
            a, b = lo + 0.382 * (hi - lo), lo + 0.618 * (hi - lo)
            da = np.hypot(*(np.asarray(c.point(a)) - pts).T)
            db = np.hypot(*(np.asarray(c.point(b)) - pts).T)
            hi, lo = np.where(da < db, b, hi), np.where(da < db, lo, a)
        best = np.minimum(best, np.hypot(*(np.asarray(c.point(0.5 * (lo + hi))) - pts).T))
    return best


def test_closed_form_feet_are_the_nearest_points_of_segments_and_arcs():
    """Segments and circular arcs give their nearest points in closed form, past their ends
    too; a projector onto a few of them projects onto each (no samples), onto more of them
    it takes the sampled guess's curve and its closed form, with a Bezier's Newton steps
    beside them: the distances agree with dense sampling either way."""
    from anisomesh.geometry.curves import Bezier
    from anisomesh.metric.nearest import CLOSED_FORM_CURVES, CurveProjector
    rng = np.random.default_rng(7)
    pts = rng.uniform(-2.0, 3.0, (3000, 2))
    pts[:200] = [1.0, 0.0] + 1e-9 * rng.normal(size=(200, 2))       # at an arc's centre
    arc = CircularArc((1.0, 0.0), 0.7, 2.0, 0.5)                    # across the angle 0 seam
    seg = Segment((-1.0, -1.0), (2.0, 0.3))
    few = [arc, seg]
    proj = CurveProjector(few, spacing=1e-2)
    assert proj._direct
    d, foot, tan, cid, t = proj.locate(pts)
    assert np.allclose(d, _brute_distance(few, pts), rtol=1e-9, atol=1e-12)
    for k, c in enumerate(few):
        sel = cid == k
        assert np.allclose(np.asarray(c.point(t[sel])), foot[sel], atol=1e-15)
        assert ((t[sel] >= c.t0) & (t[sel] <= c.t1)).all()
    assert np.array_equal(proj.distance_floor(pts), d)
    many = [Segment((0.3 * k, 0.0), (0.3 * k + 0.25, 0.1 * k)) for k in range(CLOSED_FORM_CURVES)]
    many += [arc, Bezier([(0.0, 1.0), (1.0, 2.5), (2.0, 1.0)])]
    proj = CurveProjector(many, spacing=1e-2)
    assert not proj._direct
    d = proj.project(pts)[0]
    assert np.allclose(d, _brute_distance(many, pts), rtol=1e-9, atol=1e-12)
    assert (proj.distance_floor(pts) <= d).all()


def test_a_layer_far_over_the_budget_is_refused_before_grading():
    """A 1e-7 layer asks for about 2,000 triangles along a unit wall: with ``max_sites`` 100
    the lower bound from the layer alone refuses it in a fraction of a second (the
    quadrature and the gradation grid cannot see a layer that thin; campaign seeds 12, 332:
    minutes of seeding before the budget was exceeded)."""
    import time

    import anisomesh
    from anisomesh.errors import SiteBudgetError
    from anisomesh.metric.count import count_lower_bound
    domain, metric = wall_layer(1e-7, 0.1)
    lower = count_lower_bound(metric, domain)
    assert 500 < lower
    t = time.process_time()
    try:
        anisomesh.generate(domain, metric, max_sites=100)
    except SiteBudgetError as exc:
        assert "at least" in str(exc) and exc.expected == lower
    else:
        raise AssertionError("over budget, not refused")
    assert time.process_time() - t < 2.0


def test_a_layer_near_its_budget_still_meshes():
    """The layer bound is below what meshing needs: a 1e-5 layer (lower bound 693 triangles)
    meshes with 666 sites, also with ``max_sites`` 10% above (the frame's and the outside's
    sites count while refining); a budget below half the bound is
    refused up front.  The bound stays below the converged quadrature on a layer it can
    resolve, along a wall and around a circular hole."""
    import anisomesh
    from anisomesh.errors import SiteBudgetError
    from anisomesh.metric.count import count_lower_bound
    domain, metric = wall_layer(1e-5, 0.1)
    lower = count_lower_bound(metric, domain)
    mesh = anisomesh.generate(domain, metric)
    n = len(mesh.points)
    assert lower <= mesh.n_triangles and lower / 2 <= n
    assert anisomesh.generate(domain, metric, max_sites=int(1.1 * n)).n_triangles == mesh.n_triangles
    try:
        anisomesh.generate(domain, metric, max_sites=int(lower / 2) - 1)
    except SiteBudgetError:
        pass
    else:
        raise AssertionError("below the bound, not refused")
    outer = [Segment(np.array(a, float), np.array(b, float))
             for a, b in (((0, 0), (2, 0)), ((2, 0), (2, 2)), ((2, 2), (0, 2)), ((0, 2), (0, 0)))]
    hole = [CircularArc((1.0, 1.0), 0.5, 0.0, 2 * np.pi)]
    layer = am.boundary_layer(hole, 0.002, 0.05, 1.2)
    for dom, m in ((wall_layer(1e-3, 0.05)), (Domain(outer + hole), layer)):
        assert 0.25 * am.expected_count(m, dom, rtol=0.002) < count_lower_bound(m, dom) < am.expected_count(m, dom)
    # a given thickness beyond where the normal size reaches h_tangent: one band of constant
    # density ends the layer (the bands' radii used to stop growing there, and never end)
    thick = am.boundary_layer(hole, 0.01, 0.1, 1.3, thickness=10.0)
    assert 0 < count_lower_bound(thick, Domain(outer + hole)) < am.expected_count(thick, Domain(outer + hole))


def test_a_layers_floor_is_loose_only_where_the_cap_evaluates_anyway():
    """``size_floor(pts, enough)``: where the layer's smallest size is surely below
    ``enough`` the floor may stop at a coarse sample level (the cap evaluates those points
    whatever their floor), elsewhere it is the tight floor; it is never above the layer's
    smallest size.  Points from 1e-7 to 1 off a Bezier wall, several sample levels."""
    from anisomesh.geometry.curves import Bezier

    wall = Bezier([(0.0, 0.0), (0.5, 0.6), (1.0, 0.0)])
    layer = am.boundary_layer([wall], h_normal=1e-5, h_tangent=0.05, growth=1.2)
    assert len(layer._projector._levels) > 2
    rng = np.random.default_rng(11)
    t = rng.uniform(0.0, 1.0, 20_000)
    z, d = wall.point(t), wall.derivative(t)
    normal = np.column_stack([-d[:, 1], d[:, 0]]) / np.hypot(d[:, 0], d[:, 1])[:, None]
    pts = z + (10.0 ** rng.uniform(-7, 0, len(t)))[:, None] * normal
    enough = np.full(len(pts), 0.01)
    tight, loose = layer.size_floor(pts), layer.size_floor(pts, enough)
    smallest = np.sqrt(1.0 / np.linalg.eigvalsh(layer(pts))[:, 1])
    assert (loose <= tight).all() and (tight <= smallest * (1 + 1e-9)).all()
    assert np.array_equal(loose[tight >= enough], tight[tight >= enough])
    assert (loose[tight < enough] < enough[tight < enough]).all()
    assert (loose < tight).sum() > 1000                 # coarse where it does not matter


def test_the_leaf_search_evaluates_each_distinct_point_once():
    """The quadtree's metric calls (``seeding._Once``): shared corners and the previous
    level's points are not evaluated again, and the tensors are the metric's own; the leaves
    are those of evaluating every point."""
    layer = am.boundary_layer([CircularArc((0.5, 0.5), 0.3, 0.0, 2 * np.pi)], h_normal=1e-3,
                              h_tangent=0.05, growth=1.2)
    asked = []

    def counted(pts):
        asked.append(len(pts))
        return layer(pts)

    class Plain(seeding._Once):
        def __call__(self, pts):
            return np.asarray(self.metric(pts), dtype=float)

    leaves = seeding._leaves(counted, (0.0, 0.0, 1.0, 1.0))
    once, asked[:] = sum(asked), []
    saved = seeding._Once
    try:
        seeding._Once = Plain
        plain = seeding._leaves(counted, (0.0, 0.0, 1.0, 1.0))
    finally:
        seeding._Once = saved
    assert all(np.array_equal(a, b) for a, b in zip(leaves, plain))
    assert once < 0.7 * sum(asked)
    pts = np.random.default_rng(2).uniform(0, 1, (50, 2))
    cache, asked[:] = seeding._Once(counted), []
    assert np.array_equal(cache(np.vstack([pts, pts[:10]])), layer(np.vstack([pts, pts[:10]])))
    assert np.array_equal(cache(pts[::-1]), layer(pts[::-1]))    # the last call's points
    assert asked == [50]


def test_region_of_is_exact_between_the_polygon_and_the_curve():
    """The regions' polygons cut the chords of a circle about 3e-4 inside it; points between
    a chord and the arc are inside by the exact curve (``seeding.region_of``), points just
    beyond the arc outside, and points far from it as the polygon says."""
    domain = Domain([CircularArc((0.0, 0.0), 1.0, 0.0, 2 * np.pi)])
    assert domain.chord_error.max() > 1e-4
    poly = domain.regions[0]
    xy = np.asarray(poly.exterior.coords)[:-1]
    mid = 0.5 * (xy + np.roll(xy, -1, axis=0))
    ang = np.arctan2(mid[:, 1], mid[:, 0])
    r = np.hypot(mid[:, 0], mid[:, 1])
    gap = 1.0 - r
    between = (1.0 - 0.1 * gap)[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    beyond = (1.0 + 1e-6) * np.column_stack([np.cos(ang), np.sin(ang)])
    from anisomesh.geometry.arrangement import contains_points
    assert not contains_points(poly, between[gap > 1e-5]).any()      # the polygon misses them
    assert (seeding.region_of(domain, between[gap > 1e-5]) == 0).all()
    assert (seeding.region_of(domain, beyond) == -1).all()
    rng = np.random.default_rng(4)
    far = rng.uniform(-0.9, 0.9, (500, 2))
    far = far[np.hypot(far[:, 0], far[:, 1]) < 0.9]
    assert (seeding.region_of(domain, far) == 0).all()
