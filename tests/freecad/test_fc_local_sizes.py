"""Local sizes on the document object (issue 14): curvature sizes on by default, a mesh region
on chosen sketch geometry, the boundary layer that stays a layer; each set as a property,
recomputed, verified, and kept through save/reopen."""
from __future__ import annotations

import numpy as np

from anisomesh.freecad import make_mesh_object
from anisomesh.freecad.feature import run
from anisomesh.freecad.sketch import build_domain
from anisomesh.verify import verify

from fc_sketches import rectangle_with_hole


def verified(obj):
    """Recompute ``obj`` through its proxy's run; assert the mesh verifies; return the mesh."""
    result = run(obj)
    report = verify(result.mesh, build_domain(result.sketch_geometry), result.mesh.metric)
    assert report.ok, report.failures[:3]
    assert obj.isValid() and obj.Status.startswith("OK"), obj.Status
    return result.mesh


def save_and_reopen(doc, path: str):
    """Save ``doc`` to ``path``, close it and open it again; returns the reopened document."""
    import FreeCAD
    doc.saveAs(path)
    FreeCAD.closeDocument(doc.Name)
    return FreeCAD.openDocument(path)


def nodes_on_hole(mesh, centre, radius):
    P = mesh.points
    return int(np.sum(np.abs(np.hypot(P[:, 0] - centre[0], P[:, 1] - centre[1]) - radius) < 1e-7))


def hole_edge_lengths(mesh, centre, radius):
    """Lengths of the mesh edges along the hole (consecutive hole nodes by angle)."""
    P = mesh.points - np.asarray(centre)
    on = np.abs(np.hypot(P[:, 0], P[:, 1]) - radius) < 1e-7
    ang = np.sort(np.arctan2(P[on, 1], P[on, 0]))
    gaps = np.diff(np.concatenate([ang, [ang[0] + 2 * np.pi]]))
    return 2 * radius * np.sin(gaps / 2)


def test_curvature_sizes_are_on_by_default_and_can_be_switched_off(doc):
    """Hole d = 16 in a 200 x 100 plate, base size 10: the hole's size from curvature is
    2 pi 8 / n."""
    sk = rectangle_with_hole(doc, W=100.0, L=200.0, d=16.0)
    obj = make_mesh_object(sk, h1=10.0, h2=10.0, order=1, analysis=None)
    assert obj.CurvatureElementsPerTurn == 12
    default = hole_edge_lengths(verified(obj), (100.0, 50.0), 8.0)
    # the engine meshes curves at 1/sqrt(2) to ~1.5 metric units (per 45-degree piece of a circle)
    assert default.max() <= 1.55 * 2 * np.pi * 8.0 / 12
    obj.CurvatureElementsPerTurn = 0
    plain = hole_edge_lengths(verified(obj), (100.0, 50.0), 8.0)
    obj.CurvatureElementsPerTurn = 36
    fine = hole_edge_lengths(verified(obj), (100.0, 50.0), 8.0)
    assert len(fine) >= 30 > len(plain)
    assert fine.max() <= 1.55 * 2 * np.pi * 8.0 / 36


def test_mesh_region_on_an_edge_grades_back_and_survives_save_reopen(doc, tmp_path):
    import FreeCAD
    sk = rectangle_with_hole(doc, W=100.0, L=200.0, d=20.0)
    obj = make_mesh_object(sk, h1=10.0, h2=10.0, order=1, analysis=None)
    obj.CurvatureElementsPerTurn = 0
    base = verified(obj).n_triangles
    obj.RegionGeometry = [0]                        # the bottom edge y = 0
    obj.RegionSize = 1.0
    mesh = verified(obj)
    P = mesh.points
    bottom = np.sort(P[np.abs(P[:, 1]) < 1e-9, 0])
    top = np.sort(P[np.abs(P[:, 1] - 100.0) < 1e-9, 0])
    assert 0.7 < np.diff(bottom).mean() < 1.4       # the region's size on its edge
    assert np.diff(top).mean() > 7.0                # the base size far from it
    # graded, not faded across the face: far fewer than the region's size everywhere
    assert base < mesh.n_triangles < 0.2 * 20000.0 / (np.sqrt(3) / 4)
    name = obj.Name
    d2 = save_and_reopen(doc, str(tmp_path / "region.FCStd"))
    try:
        o2 = d2.getObject(name)
        assert list(o2.RegionGeometry) == [0] and o2.RegionSize.Value == 1.0
        assert o2.CurvatureElementsPerTurn == 0
        assert o2.TriangleCount == mesh.n_triangles
    finally:
        FreeCAD.closeDocument(d2.Name)


def test_boundary_layer_on_the_object_stays_a_layer(doc):
    """Issue 14's plate (400 x 200, hole d = 50, base 8, layer 0.5 / 1.12 / 1.5): 81,000
    triangles when the layer's tangential size covered the plate; a few thousand now."""
    sk = rectangle_with_hole(doc, W=200.0, L=400.0, d=50.0)
    obj = make_mesh_object(sk, h1=8.0, h2=8.0, bl_geometry=[4], bl_normal=0.5, bl_growth=1.12,
                           bl_tangent=1.5, order=1, analysis=None)
    mesh = verified(obj)
    assert obj.BoundaryLayerThickness.Value == 0.0
    assert 2000 < obj.TriangleCount < 10000
    r = np.hypot(mesh.points[:, 0] - 200.0, mesh.points[:, 1] - 100.0) - 25.0
    assert r[(r > 1e-6)].min() < 0.75              # the first layer's cells are there
    obj.BoundaryLayerThickness = 20.0               # a thicker layer: more triangles
    verified(obj)
    assert obj.TriangleCount > mesh.n_triangles


def test_cli_sets_the_local_sizes(doc, tmp_path):
    import FreeCAD
    from test_fc_end_to_end import run_cli
    rectangle_with_hole(doc, name="Plate", W=100.0, L=200.0, d=16.0)
    path = str(tmp_path / "plate.FCStd")
    doc.saveAs(path)
    FreeCAD.closeDocument(doc.Name)
    out = run_cli(["mesh", path, "--sketch", "Plate", "--h1", "10", "--h2", "10", "--order", "1",
                   "--curvature-per-turn", "24", "--region-geometry", "0", "--region-size", "2",
                   "--bl-geometry", "4", "--bl-normal", "0.5", "--bl-tangent", "2", "--bl-thickness", "3"],
                  tmp_path)
    assert out.returncode == 0, out.stderr
    d2 = FreeCAD.openDocument(path)
    try:
        o = [o for o in d2.Objects if o.TypeId == "Fem::FemMeshObjectPython"][0]
        assert o.Status.startswith("OK"), o.Status
        assert (o.CurvatureElementsPerTurn, list(o.RegionGeometry), o.RegionSize.Value,
                o.BoundaryLayerThickness.Value) == (24, [0], 2.0, 3.0)
    finally:
        FreeCAD.closeDocument(d2.Name)


def edge_spacing(P, on):
    """Mean gap between the sorted x of the mesh points selected by ``on``."""
    return float(np.diff(np.sort(P[on, 0])).mean())


def test_fem_mesh_regions_each_with_its_size_survive_save_reopen(doc, tmp_path):
    """Several FEM MeshRegion objects (made by FEM's own factory, as for its Gmsh mesh) on one
    mesh object: an edge of the mesh's face, an edge and a vertex referred to on the sketch,
    the object's own RegionGeometry (the hole and a sketch point) beside them; each keeps its
    size and grades back to the base.  Bad regions fail the
    recompute naming the region, and the previous mesh stays."""
    import FreeCAD
    import ObjectsFem
    from fc_analyses import face_edge
    from test_fc_adapt import femmesh_arrays

    import Part
    sk = rectangle_with_hole(doc, W=100.0, L=200.0, d=20.0)
    point = sk.addGeometry(Part.Point(FreeCAD.Vector(40.0, 30.0, 0)), False)
    sk.setConstruction(point, False)
    obj = make_mesh_object(sk, h1=10.0, h2=10.0, order=1, analysis=None)
    obj.CurvatureElementsPerTurn = 0
    doc.recompute()
    face = obj.Shape.Shape
    bottom = face_edge(face, lambda e: len(e.Vertexes) == 2 and max(abs(v.Y) for v in e.Vertexes) < 1e-9)
    r_bottom = ObjectsFem.makeMeshRegion(doc, obj, 2.0, "BottomRegion")
    r_bottom.References = [(obj.Shape, bottom)]
    r_top = ObjectsFem.makeMeshRegion(doc, obj, 4.0, "TopRegion")
    r_top.References = [(sk, "Edge3")]                  # sketch edge 3: geometry 2, the top (y = 100)
    r_corner = ObjectsFem.makeMeshRegion(doc, obj, 1.0, "CornerRegion")
    r_corner.References = [(sk, "Vertex1")]             # the sketch's first vertex: (0, 0)
    obj.RegionGeometry = [4, point]                     # the hole and a sketch point, by the object's own properties
    obj.RegionSize = 3.0
    assert [r.Name for r in obj.MeshRegionList] == ["BottomRegion", "TopRegion", "CornerRegion"]
    mesh = verified(obj)
    P = mesh.points
    assert 1.4 < edge_spacing(P, (np.abs(P[:, 1]) < 1e-9) & (P[:, 0] > 20.0)) < 2.8
    assert 2.8 < edge_spacing(P, np.abs(P[:, 1] - 100.0) < 1e-9) < 5.6
    assert np.sort(np.hypot(P[:, 0], P[:, 1]))[1] < 1.5           # the corner's neighbours
    assert 2.1 < hole_edge_lengths(mesh, (100.0, 50.0), 10.0).mean() < 4.2
    assert np.sort(np.hypot(P[:, 0] - 40.0, P[:, 1] - 30.0))[1:4].max() < 6.0
    left = (np.abs(P[:, 0]) < 1e-9) & (P[:, 1] > 40.0) & (P[:, 1] < 60.0)
    assert left.sum() <= 4                                         # the base size between them

    # a region without a size, or on geometry off the sketch: the recompute fails, the mesh stays
    nodes = obj.FemMesh.NodeCount
    r_top.CharacteristicLength = 0.0
    doc.recompute()
    assert not obj.isValid() and "TopRegion" in obj.Status and "CharacteristicLength" in obj.Status
    assert obj.FemMesh.NodeCount == nodes
    r_top.CharacteristicLength = 4.0
    box = doc.addObject("Part::Box", "Box")           # its top edges are 10 mm above the sketch
    r_top.References = [(box, "Edge10")]
    doc.recompute()
    assert not obj.isValid() and "TopRegion" in obj.Status and "Box.Edge10" in obj.Status, obj.Status
    assert obj.FemMesh.NodeCount == nodes
    r_top.References = [(sk, "Edge3")]
    doc.removeObject("Box")

    xyz = femmesh_arrays(obj.FemMesh)[1]
    name = obj.Name
    d2 = save_and_reopen(doc, str(tmp_path / "regions.FCStd"))
    try:
        o2 = d2.getObject(name)
        assert [r.Name for r in o2.MeshRegionList] == ["BottomRegion", "TopRegion", "CornerRegion"]
        o2.touch()
        d2.recompute()
        assert o2.isValid() and o2.Status.startswith("OK"), o2.Status
        assert np.array_equal(femmesh_arrays(o2.FemMesh)[1], xyz)
    finally:
        FreeCAD.closeDocument(d2.Name)
