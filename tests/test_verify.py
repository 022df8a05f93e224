"""Tests of anisomesh.verify on meshes built independently of the engine.

Valid meshes: the unit square (four Segments), a jittered lattice with nodes exactly on the
sides, triangulated by scipy's Delaunay in the coordinates mapped by F (M = F^T F constant):
for a constant metric that is exactly the anisotropic Delaunay triangulation.  Each broken
variant changes one thing and must be caught by the matching check.
"""
import json
import os

import numpy as np
import pytest
from scipy.spatial import Delaunay

from anisomesh.geometry import Domain, Segment
from anisomesh.mesh import Mesh
from anisomesh.verify import SiteIndex, verify

CORNERS = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]


def square():
    curves = [Segment(CORNERS[i], CORNERS[(i + 1) % 4]) for i in range(4)]
    return Domain(curves), curves


def constant(M):
    M = np.asarray(M, dtype=float)
    return lambda xy: np.broadcast_to(M, (len(np.atleast_2d(xy)), 2, 2)).copy()


def lattice_mesh(curves, F, nx, ny, seed=0, jitter=0.15, interior=None):
    """Mesh of the unit square: nx x ny cells, boundary nodes exactly on the Segments."""
    rng = np.random.default_rng(seed)
    pts, edges, ecurve, eparams = [], [], [], []
    index = {}

    def node(xy):
        key = (round(xy[0], 12), round(xy[1], 12))
        if key not in index:
            index[key] = len(pts)
            pts.append(np.asarray(xy, dtype=float))
        return index[key]

    for c, n in zip(range(4), (nx, ny, nx, ny)):
        t = np.arange(n + 1) / n
        xy = curves[c].point(t)
        ids = [node(p) for p in xy]
        for k in range(n):
            edges.append((ids[k], ids[k + 1]))
            ecurve.append(c)
            eparams.append((t[k], t[k + 1]))
    if interior is None:
        gx, gy = np.meshgrid(np.arange(1, nx) / nx, np.arange(1, ny) / ny, indexing="ij")
        interior = np.column_stack([gx.ravel(), gy.ravel()])
        interior = interior + rng.uniform(-jitter, jitter, interior.shape) / np.array([nx, ny])
    P = np.vstack([np.array(pts), interior])
    tri = Delaunay(P @ np.asarray(F, dtype=float).T).simplices.astype(np.int64)
    a, b, c = P[tri[:, 0]], P[tri[:, 1]], P[tri[:, 2]]
    cw = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]) < 0
    tri[cw] = tri[cw][:, [0, 2, 1]]
    return Mesh(points=P, triangles=tri, regions=np.zeros(len(tri), dtype=np.int64),
                edges=np.array(edges, dtype=np.int64), edge_curve=np.array(ecurve, dtype=np.int64),
                edge_params=np.array(eparams, dtype=float), exempt=np.zeros(len(tri), dtype=bool),
                curves=curves, stats={"source": "test lattice"})


def replace(mesh, **kw):
    d = dict(points=mesh.points.copy(), triangles=mesh.triangles.copy(), regions=mesh.regions.copy(),
             edges=mesh.edges.copy(), edge_curve=mesh.edge_curve.copy(), edge_params=mesh.edge_params.copy(),
             exempt=mesh.exempt.copy(), curves=mesh.curves, stats=dict(mesh.stats))
    d.update(kw)
    if "triangles" in kw:                      # per-triangle arrays follow the triangles
        d["regions"] = np.zeros(len(kw["triangles"]), dtype=np.int64)
        d["exempt"] = np.zeros(len(kw["triangles"]), dtype=bool)
    return Mesh(**d)


@pytest.fixture(scope="module")
def iso():
    domain, curves = square()
    F = 10.0 * np.eye(2)
    return domain, lattice_mesh(curves, F, 10, 10), constant(F.T @ F)


@pytest.fixture(scope="module")
def aniso():
    domain, curves = square()
    F = np.diag([4.0, 400.0])                  # M = 16 diag(1, 1e4): cells 0.25 x 0.0025
    return domain, lattice_mesh(curves, F, 4, 400, seed=1), constant(F.T @ F)


def interior_edge(mesh):
    """An interior edge whose two triangles form a convex quad, with the quad's nodes."""
    T = mesh.triangles
    owner = {}
    for t, tri in enumerate(T):
        for i in range(3):
            owner.setdefault(tuple(sorted((tri[i], tri[(i + 1) % 3]))), []).append((t, tri[(i + 2) % 3]))
    for (a, b), lst in sorted(owner.items()):
        if len(lst) == 2:
            (t1, c), (t2, d) = lst
            P = mesh.points

            def orient(p, q, r):
                return (P[q, 0] - P[p, 0]) * (P[r, 1] - P[p, 1]) - (P[q, 1] - P[p, 1]) * (P[r, 0] - P[p, 0])
            if orient(c, d, a) * orient(c, d, b) < 0 and P[[a, b, c, d], 1].min() > 0.3:
                return t1, t2, a, b, c, d
    raise AssertionError("no flippable edge")


def test_valid_isotropic_mesh_passes(iso):
    domain, mesh, metric = iso
    rep = verify(mesh, domain, metric)
    assert rep.ok, str(rep)
    f = rep.figures
    assert f["triangles"] == len(mesh.triangles) and f["points"] == len(mesh.points)
    assert 20.0 < f["angle_min"] <= f["angle_p1"] <= f["angle_mean"] < 90.0
    assert 0.6 < f["edge_length_mean"] < 1.6 and f["tau_max"] == pytest.approx(1.0)
    assert f["centroid_angle_min"] == pytest.approx(f["angle_min"])
    assert f["mesh_stats"] == {"source": "test lattice"}
    json.dumps(rep.to_dict())
    assert "OK" in str(rep)


def test_valid_anisotropic_mesh_passes(aniso):
    domain, mesh, metric = aniso
    rep = verify(mesh, domain, metric)
    assert rep.ok, str(rep)
    # the same mesh is poor as seen by an isotropic metric
    iso_rep = verify(mesh, domain, constant(np.eye(2)), check_delaunay=False)
    assert "quality.angle" in iso_rep.counts


def test_flipped_triangle(iso):
    domain, mesh, metric = iso
    T = mesh.triangles.copy()
    T[5] = T[5][[0, 2, 1]]
    rep = verify(replace(mesh, triangles=T), domain, metric)
    assert "triangulation.orientation" in rep.counts
    assert any(f.ids == (5,) for f in rep.failures if f.check == "triangulation.orientation")


def test_node_off_curve(iso):
    domain, mesh, metric = iso
    P = mesh.points.copy()
    k = 3                                       # an inner node of the bottom side
    node = mesh.edges[k, 0]
    assert 0 < P[node, 0] < 1 and P[node, 1] == 0
    P[node, 1] -= 1e-6
    rep = verify(replace(mesh, points=P), domain, metric)
    assert set(rep.counts) >= {"curves.on_curve"}
    assert rep.counts["curves.on_curve"] == 2   # the two curve edges at that node


def test_non_delaunay_edge(iso):
    domain, mesh, metric = iso
    t1, t2, a, b, c, d = interior_edge(mesh)
    T = mesh.triangles.copy()
    T[t1], T[t2] = (c, d, a), (d, c, b)
    P = mesh.points
    for t in (t1, t2):                          # keep counter-clockwise
        p, q, r = P[T[t]]
        if (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]) < 0:
            T[t] = T[t][[0, 2, 1]]
    rep = verify(replace(mesh, triangles=T), domain, metric)
    assert set(rep.counts) == {"delaunay.vertex"} or set(rep.counts) == {"delaunay.vertex", "quality.angle"}
    assert rep.counts["delaunay.vertex"] == 2


def test_poor_angle(iso):
    domain, mesh, metric = iso
    P = mesh.points.copy()
    v = len(P) - 45                             # an interior node, moved towards a neighbour
    T = mesh.triangles
    nb = [w for w in np.unique(T[np.any(T == v, axis=1)]) if w != v]
    w = nb[0]
    P[v] = P[v] + 0.6 * (P[w] - P[v])
    rep = verify(replace(mesh, points=P), domain, metric, check_delaunay=False)
    assert "quality.angle" in rep.counts
    assert "triangulation.orientation" not in rep.counts
    assert rep.figures["angle_min"] < 20.0


def test_encroached_curve(iso):
    domain, mesh, metric = iso
    # a valid Delaunay triangulation with a node close to the middle of a bottom edge
    interior = mesh.points[44:].copy()
    interior = np.vstack([interior, [[0.35, 0.02]]])
    bad = lattice_mesh(mesh.curves, 10.0 * np.eye(2), 10, 10, interior=interior)
    rep = verify(bad, domain, metric)
    assert "curves.encroached" in rep.counts
    assert "delaunay.vertex" not in rep.counts and "triangulation.boundary" not in rep.counts


def test_missing_curve_edge(iso):
    domain, mesh, metric = iso
    E, EP = mesh.edges.copy(), mesh.edge_params.copy()
    # curve 0 claims an edge over two lattice steps: node 2 is skipped
    E = np.vstack([E[:1], [[E[1, 0], E[2, 1]]], E[3:]])
    EP = np.vstack([EP[:1], [[EP[1, 0], EP[2, 1]]], EP[3:]])
    EC = np.concatenate([mesh.edge_curve[:2], mesh.edge_curve[3:]])
    rep = verify(replace(mesh, edges=E, edge_params=EP, edge_curve=EC), domain, metric)
    assert "curves.edge" in rep.counts and "triangulation.boundary" in rep.counts


def test_hole(iso):
    domain, mesh, metric = iso
    T = np.delete(mesh.triangles, 60, axis=0)
    rep = verify(replace(mesh, triangles=T), domain, metric)
    assert "triangulation.area" in rep.counts and "triangulation.boundary" in rep.counts
    assert "OK" not in str(rep) and "FAILED" in str(rep)


def test_duplicate_triangle(iso):
    domain, mesh, metric = iso
    T = np.vstack([mesh.triangles, mesh.triangles[7:8]])
    rep = verify(replace(mesh, triangles=T), domain, metric)
    assert "triangulation.duplicate" in rep.counts and "triangulation.area" in rep.counts


def test_bad_input_is_reported_not_raised(iso):
    domain, mesh, metric = iso
    T = mesh.triangles.copy()
    T[0, 0] = len(mesh.points) + 5
    rep = verify(replace(mesh, triangles=T), domain, metric)
    assert not rep.ok and "input.mesh" in rep.counts
    rep = verify(mesh, domain, lambda xy: -np.ones((len(xy), 2, 2)))
    assert "input.metric" in rep.counts
    json.dumps(rep.to_dict())


def test_failures_are_capped_but_counted(aniso):
    domain, mesh, _ = aniso
    rep = verify(mesh, domain, constant(np.eye(2)), check_delaunay=False)
    n = rep.counts["quality.angle"]
    assert n > 20
    assert sum(1 for f in rep.failures if f.check == "quality.angle") == 20


@pytest.mark.parametrize("aniso_ratio", [1.0, 30.0])
def test_site_index_equals_brute_force(aniso_ratio):
    rng = np.random.default_rng(int(aniso_ratio))
    n = 400
    P = rng.uniform(0, 1, (n, 2))
    th = rng.uniform(0, np.pi, n)
    h1 = rng.uniform(0.01, 0.1, n)                 # several lam_min buckets
    h2 = h1 * rng.uniform(1, aniso_ratio, n)
    R = np.stack([np.stack([np.cos(th), -np.sin(th)], -1), np.stack([np.sin(th), np.cos(th)], -1)], -2)
    D = np.zeros((n, 2, 2))
    D[:, 0, 0], D[:, 1, 1] = 1 / h1 ** 2, 1 / h2 ** 2
    M = R @ D @ np.swapaxes(R, 1, 2)
    Q = rng.uniform(-0.2, 1.2, (300, 2))
    diff = Q[:, None, :] - P[None]
    d2 = np.einsum("qsi,sij,qsj->qs", diff, M, diff)          # brute force (300, 400)
    index = SiteIndex(P, M)
    assert len(index.buckets) > 1
    ids, best = index.nearest(Q)
    np.testing.assert_array_equal(ids, np.argmin(d2, axis=1))
    np.testing.assert_allclose(best, d2.min(axis=1), rtol=1e-12)
    s2 = np.sort(d2, axis=1)
    r2 = 0.5 * (s2[:, 4] + s2[:, 5])        # the 5 nearest inside, no rank on the radius (no rounding ties)
    qi, si, dd = index.candidates(Q, r2)
    got = set(zip(qi.tolist(), si.tolist()))
    want = set(zip(*np.nonzero(d2 < r2[:, None])))
    assert got == {(int(a), int(b)) for a, b in want}


def test_small_input_angle_exemptions():
    """A 30 degree corner: the apex triangle and the one opposite the shell edge are exempt."""
    c30, s30 = np.cos(np.pi / 6), np.sin(np.pi / 6)
    A, B, C = (0.0, 0.0), (1.0, 0.0), (c30, s30)
    curves = [Segment(A, B), Segment(B, C), Segment(C, A)]
    domain = Domain(curves)
    P = np.array([A, B, C, curves[0].point(0.5), curves[2].point(0.5)])
    T = np.array([[0, 3, 4], [3, 1, 2], [3, 2, 4]])      # apex, far, and shell triangle
    mesh = Mesh(points=P, triangles=T, regions=np.zeros(3, dtype=np.int64),
                edges=np.array([[0, 3], [3, 1], [1, 2], [2, 4], [4, 0]]),
                edge_curve=np.array([0, 0, 1, 2, 2]),
                edge_params=np.array([[0, .5], [.5, 1], [0, 1], [0, .5], [.5, 1]]),
                exempt=np.zeros(3, dtype=bool), curves=curves)
    rep = verify(mesh, domain, constant(np.eye(2)), min_angle=40.0)
    assert rep.ok, str(rep)
    assert rep.figures["exempt"] == 2 and rep.figures["angle_min"] > 40.0
    rep = verify(mesh, domain, constant(np.eye(2)), min_angle=60.0)   # the far triangle is poor
    assert rep.counts.get("quality.angle") == 2 and rep.figures["exempt"] == 1


def _thin_corner_mesh():
    """A 30 degree corner at the origin whose apex triangle is a sliver: the node on the
    third side sits at 0.95 of the way from C to the apex."""
    c30, s30 = np.cos(np.pi / 6), np.sin(np.pi / 6)
    A, B, C = (0.0, 0.0), (1.0, 0.0), (c30, s30)
    curves = [Segment(A, B), Segment(B, C), Segment(C, A)]
    P = np.array([A, B, C, curves[0].point(0.5), curves[2].point(0.95)])
    T = np.array([[0, 3, 4], [3, 1, 2], [3, 2, 4]])      # thin apex triangle, far, shell
    mesh = Mesh(points=P, triangles=T, regions=np.zeros(3, dtype=np.int64),
                edges=np.array([[0, 3], [3, 1], [1, 2], [2, 4], [4, 0]]),
                edge_curve=np.array([0, 0, 1, 2, 2]),
                edge_params=np.array([[0, .5], [.5, 1], [0, 1], [0, .95], [.95, 1]]),
                exempt=np.zeros(3, dtype=bool), curves=curves)
    return mesh, Domain(curves)


def test_exempt_triangle_below_the_small_corner_floor_fails():
    """An apex triangle of a 30 degree corner may be poor, but not below the shell floor
    asin((sqrt 3/2) sin 15 deg) = 12.95 deg: a 3.1 degree sliver at the apex is reported."""
    mesh, domain = _thin_corner_mesh()
    rep = verify(mesh, domain, constant(np.eye(2)), min_angle=20.0, check_delaunay=False)
    assert rep.counts.get("quality.floor") == 1, str(rep)
    assert "12.95" in [f.message for f in rep.failures if f.check == "quality.floor"][0]
    assert rep.figures["exempt_floor_margin"] < 0


def test_the_floor_takes_the_input_angle_in_the_apex_metric():
    """The same 30 degree corner under diag(1, 1/4): the corner is 16.10 degrees in the metric
    (small both ways), so the floor is asin((sqrt 3/2) sin 8.05 deg) = 6.96 deg, not the 12.95
    of the Euclidean angle (seeds 140 and 215 of the campaign: 14 and 6 degree corners in
    the metric, 46 and 38 in Euclidean terms, were held to the Euclidean floor)."""
    mesh, domain = _thin_corner_mesh()
    rep = verify(mesh, domain, constant(np.diag([1.0, 0.25])), min_angle=20.0, check_delaunay=False)
    floors = [f.message for f in rep.failures if f.check == "quality.floor"]
    assert floors and all("floor 6.96" in m and "input angle 16.10" in m for m in floors), str(rep)


def graded_metric(xy):
    """Rotating, graded anisotropic metric: a uniform lattice is far from its Delaunay mesh."""
    xy = np.atleast_2d(xy)
    th, h2 = 3 * xy[:, 0], 0.1 * (1 + 5 * xy[:, 1])
    c, s = np.cos(th), np.sin(th)
    R = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    D = np.zeros((len(xy), 2, 2))
    D[:, 0, 0], D[:, 1, 1] = 100.0, 1 / h2 ** 2
    return R @ D @ np.swapaxes(R, 1, 2)


def test_arc_wedge_check_matches_dense_sampling(iso):
    """Interior arcs flagged as leaving their wedge == those found by sampling the bisector."""
    from anisomesh.voronoi.conic import voronoi_vertices_all_roots_batch
    domain, mesh, _ = iso
    rep = verify(mesh, domain, graded_metric)
    P, T = mesh.points, mesh.triangles
    M = graded_metric(P)

    def d2_all(z):
        d = z - P
        return np.einsum("ni,nij,nj->n", d, M, d)

    # Voronoi vertices by brute force over all sites
    roots = voronoi_vertices_all_roots_batch(P[T], M[T])
    vq = {}
    for t in range(len(T)):
        for r in roots[t]:
            if np.isfinite(r).all():
                d = d2_all(r)
                own = d[T[t]].mean()
                d[T[t]] = np.inf
                if d.min() >= own * (1 - 1e-9) ** 2:
                    vq[t] = r
                    break
    edges = {}
    for t, tri in enumerate(T):
        for i in range(3):
            edges.setdefault(tuple(sorted((int(tri[i]), int(tri[(i + 1) % 3])))), []).append(t)
    dense = set()
    for (a, b), ts in edges.items():
        if len(ts) != 2 or ts[0] not in vq or ts[1] not in vq:
            continue
        q1, q2 = vq[ts[0]], vq[ts[1]]
        ch = q2 - q1
        n = np.array([-ch[1], ch[0]])
        for t in np.linspace(0.001, 0.999, 300):
            o = q1 + t * ch                                      # bisector point above o
            A = n @ M[a] @ n - n @ M[b] @ n
            B = n @ M[a] @ (o - P[a]) - n @ M[b] @ (o - P[b])
            C = (o - P[a]) @ M[a] @ (o - P[a]) - (o - P[b]) @ M[b] @ (o - P[b])
            ss = np.roots([A, 2 * B, C])
            ss = np.real(ss[np.isreal(ss)])
            if not len(ss) or abs(ss[np.argmin(abs(ss))]) > 0.5:
                continue
            z = o + ss[np.argmin(abs(ss))] * n
            inside = (z - P[a]) @ M[a] @ (P[b] - P[a]) > 0 and (z - P[b]) @ M[b] @ (P[a] - P[b]) > 0
            d = d2_all(z)
            r2 = d[a]
            d[[a, b]] = np.inf
            if not inside and d.min() >= r2 * (1 - 1e-9) ** 2:
                dense.add((a, b))
                break
    flagged = {tuple(sorted(f.ids)) for f in rep.failures
               if f.check == "delaunay.wedge" and "arc" in f.message}
    interior = {e for e, ts in edges.items() if len(ts) == 2}
    assert rep.counts["delaunay.wedge"] < 20                     # all stored
    assert dense and flagged & interior == dense


@pytest.fixture(scope="module")
def bridged_disk():
    """A disk bridged to the boundary (its arc an interior curve) meshed by the engine under a
    100:1 metric: long edges along the arc."""
    import anisomesh
    from anisomesh import metric as am
    from anisomesh.geometry import CircularArc, Domain, Segment

    curves = [Segment((0, 0), (1, 0)), Segment((1, 0), (1, 1)), Segment((1, 1), (0, 1)),
              Segment((0, 1), (0, 0.3)), Segment((0, 0.3), (0, 0)), Segment((0, 0.3), (0.2, 0.3)),
              CircularArc((0.3, 0.3), 0.1, np.pi, 3 * np.pi)]
    domain = Domain(curves)
    mesh = anisomesh.generate(domain, am.constant(0.15, 0.0015, 0.3))
    return domain, mesh, verify(mesh, domain, mesh.metric)


def test_region_areas_allow_the_chord_error_of_interior_curves(bridged_disk):
    """With long edges along the arc the straight triangles miss the arc's segments, on both
    sides of it: the areas still pass.  Mislabelled regions are still caught.  (The mesh's
    encroachment is tested below.)"""
    domain, mesh, report = bridged_disk
    assert report.ok, str(report)
    import dataclasses
    disk = int(np.argmin([r.area for r in domain.regions]))
    wrong = mesh.regions.copy()
    wrong[np.flatnonzero(mesh.regions == disk)[:20]] = 1 - disk
    bad = dataclasses.replace(mesh, regions=wrong)
    assert "triangulation.regions" in {f.check for f in verify(bad, domain, mesh.metric).failures}


def test_engine_mesh_of_the_bridged_disk_is_not_encroached(bridged_disk):
    """The exact encroachment test on the engine's mesh of the bridged disk.  When the engine
    sampled 15 points per curve edge, arc node 1796 owned 2.3% of curve edge (1800, 1801)
    between the samples 1/2 and 5/9 (confirmed by 2e6-point brute force); the engine's exact
    predicate (issue 13) leaves no such sliver."""
    assert "curves.encroached" not in bridged_disk[2].counts, str(bridged_disk[2])


def _stretched(n, rng, ratio, turning):
    """Sites on the unit square with tensors of sizes (h, h / ratio), directions turning by
    ``turning`` radians across the square."""
    P = rng.uniform(0, 1, (n, 2))
    th = 0.3 + turning * P[:, 0]
    h1 = 0.05 * (1 + P[:, 1])
    R = np.stack([np.stack([np.cos(th), -np.sin(th)], -1), np.stack([np.sin(th), np.cos(th)], -1)], -2)
    D = np.zeros((n, 2, 2))
    D[:, 0, 0], D[:, 1, 1] = 1 / h1 ** 2, (ratio / h1) ** 2
    return P, R @ D @ np.swapaxes(R, 1, 2)


@pytest.mark.parametrize("ratio, turning, offset", [(300.0, 0.0, 0.0), (1000.0, 3.0, 0.0), (100.0, 6.3, 1e6)])
def test_site_index_equals_brute_force_for_stretched_turning_tensors(ratio, turning, offset):
    """The bucket tensors bound every site's tensor from below: no site is ever missed, also
    for strongly stretched tensors that turn, and far from the origin (rounding allowance)."""
    rng = np.random.default_rng(int(ratio))
    P, M = _stretched(3000, rng, ratio, turning)
    P = P + offset
    Q = rng.uniform(-0.1, 1.1, (500, 2)) + offset
    diff = Q[:, None, :] - P[None]
    d2 = np.einsum("qsi,sij,qsj->qs", diff, M, diff)
    index = SiteIndex(P, M)
    ids, best = index.nearest(Q)
    np.testing.assert_array_equal(ids, np.argmin(d2, axis=1))
    s2 = np.sort(d2, axis=1)
    r2 = 0.5 * (s2[:, 7] + s2[:, 8])                           # between ranks: no rounding ties
    qi, si, _ = index.candidates(Q, r2)
    assert set(zip(qi.tolist(), si.tolist())) == {(int(a), int(b)) for a, b in zip(*np.nonzero(d2 < r2[:, None]))}


def test_site_index_examines_few_sites_under_a_stretched_metric(monkeypatch):
    """Under a 300:1 metric a Euclidean radius r / sqrt(lam_min) holds ~pi 300 r^2 sites; the
    bucket tensor keeps the sites examined per query near the ones really within r (verify
    took 6 s on a 23k-triangle mesh at 300:1, 0.5 s with this)."""
    import importlib
    vmod = importlib.import_module("anisomesh.verify.sites")
    rng = np.random.default_rng(3)
    P, M = _stretched(20000, rng, 300.0, 0.0)
    index = SiteIndex(P, M)
    examined = []
    d2_exact = vmod.d2
    monkeypatch.setattr(vmod, "d2", lambda q, w, m: examined.append(len(q)) or d2_exact(q, w, m))
    Q = rng.uniform(0.2, 0.8, (2000, 2))
    qi, _, _ = index.candidates(Q, np.full(len(Q), 1.0))
    within = len(qi) / len(Q)
    assert within > 1 and sum(examined) / len(Q) < 4 * within


def test_a_lone_crossing_on_another_branch_of_the_bisector_is_no_wedge_exit():
    """280 triangles of campaign seed 89's mesh (a 4,937:1 layer; ``tests/data/seed89_wedge.npz``,
    the nodes' tensors stored) by the boundary edges (2, 3) and (3, 4): the wedge line through
    one end meets the bisector at a point that projects between the arc's ends and has no
    nearer site (beyond the boundary curve, where the mesh has none), while the line's other
    point has a nearer site.  An arc with both ends inside the wedge crosses a line twice or
    not at all, so that lone point is another branch: the verifier used to call the arcs
    leaving their wedge, and does not now."""
    from scipy.spatial import cKDTree

    from anisomesh.mesh import Mesh
    from anisomesh.voronoi.predicates import dist2, wedge_bisector_points
    from campaign import cases

    data = np.load(os.path.join(os.path.dirname(__file__), "data", "seed89_wedge.npz"))
    domain, _, _ = cases.build(cases.draw(89))
    P, M = data["points"], data["metric"]
    mesh = Mesh(points=P, triangles=data["triangles"], regions=data["regions"], edges=data["edges"],
                edge_curve=data["edge_curve"], edge_params=data["edge_params"], exempt=data["exempt"],
                curves=list(domain.curves))
    tree = cKDTree(P)
    rep = verify(mesh, domain, lambda xy: M[tree.query(np.atleast_2d(xy))[1]])
    assert not [f for f in rep.failures if f.check.startswith("delaunay")], str(rep)
    a, b = int(data["a"]), int(data["b"])
    Z = wedge_bisector_points(P[[a]], M[[a]], P[[b]], M[[b]])[0]
    nearest = [int(np.argmin(dist2(np.broadcast_to(z, P.shape), P, M))) if np.isfinite(z).all() else -1 for z in Z]
    lines = [nearest[:2], nearest[2:]]
    # one line has a point owned by a or b and a partner owned by another site
    assert any((n[0] in (a, b)) != (n[1] in (a, b)) and -1 not in n for n in lines), nearest
