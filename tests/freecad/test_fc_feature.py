"""The document object: properties, recompute, groups, analysis, save/reopen, failed recompute."""
from __future__ import annotations



import FreeCAD
import Part

from anisomesh.freecad import make_mesh_object
from anisomesh.freecad.settings import MeshSettings, settings_from

from fc_sketches import lines_arcs_sketch

V = FreeCAD.Vector


def test_object_meshes_and_survives_save_reopen(doc, tmp_path):
    import ObjectsFem
    sk = lines_arcs_sketch(doc)
    analysis = ObjectsFem.makeAnalysis(doc, "Analysis")
    obj = make_mesh_object(sk, h1=3.0, h2=1.0, angle=30.0, min_angle=20.0)
    assert obj.TypeId == "Fem::FemMeshObjectPython" and obj.Proxy.Type == "Fem::FemMeshAnisomesh"
    assert obj in analysis.Group                       # joined the document's only analysis
    assert obj.Shape.Proxy.Type == "Anisomesh::SketchFace" and obj.Shape not in analysis.Group
    doc.recompute()
    assert obj.isValid(), obj.Status
    fm = obj.FemMesh
    assert obj.NodeCount == fm.NodeCount > 100 and obj.TriangleCount == fm.FaceCount
    assert obj.Status.startswith("OK") and obj.MinMetricAngle >= 20.0 - 1e-6
    assert obj.ElementOrder == "2nd" and len(fm.getElementNodes(1)) == 6
    groups = {fm.getGroupName(g) for g in fm.Groups}
    assert groups == {f"Edge{i}" for i in range(1, 10)} | {f"Edge{i}_Nodes" for i in range(1, 10)}
    # results are read-only in the property editor
    assert "ReadOnly" in obj.getEditorMode("NodeCount")
    # FEM finds the mesh nodes on the face's edges (what constraints use)
    # groups are named after the face's edges, as FEM constraints reference them
    edges = obj.Shape.Shape.Edges
    k = [i for i, e in enumerate(edges) if e.Curve.TypeId == "Part::GeomCircle" and e.isClosed()][0]
    hole_nodes = fm.getNodesByEdge(edges[k])
    gid = [g for g in fm.Groups if fm.getGroupName(g) == f"Edge{k + 1}_Nodes"][0]
    assert sorted(hole_nodes) == sorted(fm.getGroupElements(gid))
    path = str(tmp_path / "saved.FCStd")
    before = (fm.NodeCount, fm.FaceCount, fm.EdgeCount, obj.H1.Value, obj.Angle.Value, obj.Status)
    nodes = {k: fm.getNodeById(k) for k in (1, fm.NodeCount)}
    doc.saveAs(path)
    obj_name, sk_name = obj.Name, sk.Name
    FreeCAD.closeDocument(doc.Name)
    d2 = FreeCAD.openDocument(path)
    try:
        o2 = d2.getObject(obj_name)
        f2 = o2.FemMesh
        assert type(o2.Proxy).__module__ == "anisomesh.freecad.feature"
        assert (f2.NodeCount, f2.FaceCount, f2.EdgeCount, o2.H1.Value, o2.Angle.Value, o2.Status) == before
        assert settings_from(o2) == MeshSettings(h1=3.0, h2=1.0, angle=30.0)
        for k, p in nodes.items():
            assert (f2.getNodeById(k) - p).Length < 1e-9
        assert o2.Sketch.Name == sk_name and o2.Shape.Shape.isValid()
        assert o2 in d2.getObject("Analysis").Group
        # the restored object meshes again with a changed setting
        o2.ElementOrder = "1st"
        d2.recompute()
        assert o2.isValid() and len(o2.FemMesh.getElementNodes(1)) == 3
    finally:
        FreeCAD.closeDocument(d2.Name)


def test_failed_recompute_keeps_previous_mesh(doc):
    sk = lines_arcs_sketch(doc)
    obj = make_mesh_object(sk, h1=4.0, h2=4.0, analysis=None)
    doc.recompute()
    good = obj.FemMesh.NodeCount
    assert good > 0
    # a crossing line makes the sketch invalid
    bad = sk.addGeometry(Part.LineSegment(V(-5, 10, 0), V(10, 10, 0)), False)
    doc.recompute()
    assert not obj.isValid() and obj.Shape.isValid()      # the face keeps its shape, the mesh says why
    assert obj.FemMesh.NodeCount == good and obj.NodeCount == good
    assert obj.Status.startswith("Failed") and f"sketch geometry {bad}" in obj.Status
    # a bad expression: the message names it, the mesh still stays
    sk.delGeometry(bad)
    obj.SizeMode = "Expressions"
    obj.H1Expression = "3 + import(x)"
    doc.recompute()
    assert not obj.isValid() and obj.FemMesh.NodeCount == good and "Failed" in obj.Status
    assert "import" in obj.Status
    obj.H1Expression = "2 + 0.1*x"
    obj.H2Expression = "2"
    doc.recompute()
    assert obj.isValid() and obj.Status.startswith("OK") and obj.FemMesh.NodeCount != good


def test_document_saved_with_the_former_part_link_is_migrated_to_shape(doc, tmp_path):
    """Documents saved before the face link was named ``Shape`` (FreeCAD 1.x FEM reads only
    ``Shape``) open with ``Shape`` linking the same face and no ``Part`` left."""
    sk = lines_arcs_sketch(doc)
    obj = make_mesh_object(sk, h1=4.0, h2=4.0, analysis=None)
    doc.recompute()
    face_name = obj.Shape.Name
    obj.addProperty("App::PropertyLink", "Part", "Mesh", "former face link")
    obj.Part = obj.Shape
    obj.removeProperty("Shape")
    path = str(tmp_path / "legacy.FCStd")
    doc.saveAs(path)
    name = obj.Name
    FreeCAD.closeDocument(doc.Name)
    d2 = FreeCAD.openDocument(path)
    try:
        o2 = d2.getObject(name)
        assert "Part" not in o2.PropertiesList
        assert o2.getTypeIdOfProperty("Shape") == "App::PropertyLinkGlobal"
        assert o2.Shape is not None and o2.Shape.Name == face_name
        o2.H1 = 3.0
        d2.recompute()
        assert o2.isValid(), o2.Status
    finally:
        FreeCAD.closeDocument(d2.Name)


def test_min_metric_angle_is_the_guaranteed_figure_of_the_graded_metric(doc):
    """``MinMetricAngle`` is the smallest angle in ``mesh.metric`` (graded: the metric the
    min-angle guarantee and the verifier speak of), not in the settings' raw metric, from which
    a graded boundary layer differs (there the raw figure is about 10 deg for MinAngle 20)."""
    from anisomesh.freecad.feature import run
    from anisomesh.freecad.sketch import build_domain
    from anisomesh.verify import verify
    obj = make_mesh_object(lines_arcs_sketch(doc), h1=4.0, h2=4.0, bl_geometry=[8], bl_normal=0.2,
                           bl_growth=1.3, bl_tangent=1.0, order=1, analysis=None)
    result = run(obj)
    report = verify(result.mesh, build_domain(result.sketch_geometry), result.mesh.metric)
    assert report.ok, report.failures[:3]
    assert report.figures["exempt"] == 0
    assert abs(obj.MinMetricAngle - report.figures["angle_min"]) < 1e-9
    assert obj.MinMetricAngle >= obj.MinAngle.Value - 1e-9
