"""The document object: properties, recompute, groups, analysis, save/reopen, failed recompute."""
from __future__ import annotations



import FreeCAD
import Part

from anisomesh.freecad import make_mesh_object
from anisomesh.freecad.feature import settings_from
from anisomesh.freecad.settings import MeshSettings

from fc_sketches import lines_arcs_sketch

V = FreeCAD.Vector


def test_object_meshes_and_survives_save_reopen(doc, tmp_path):
    import ObjectsFem
    sk = lines_arcs_sketch(doc)
    analysis = ObjectsFem.makeAnalysis(doc, "Analysis")
    obj = make_mesh_object(sk, h1=3.0, h2=1.0, angle=30.0, min_angle=20.0)
    assert obj.TypeId == "Fem::FemMeshObjectPython" and obj.Proxy.Type == "Fem::FemMeshAnisomesh"
    assert obj in analysis.Group                       # joined the document's only analysis
    assert obj.Part.Proxy.Type == "Anisomesh::SketchFace" and obj.Part not in analysis.Group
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
    hole = [e for e in obj.Part.Shape.Edges if e.Curve.TypeId == "Part::GeomCircle" and e.isClosed()][0]
    hole_nodes = fm.getNodesByEdge(hole)
    gid = [g for g in fm.Groups if fm.getGroupName(g) == "Edge9_Nodes"][0]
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
        assert o2.Sketch.Name == sk_name and o2.Part.Shape.isValid()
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
    assert not obj.isValid() and obj.Part.isValid()      # the face keeps its shape, the mesh says why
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
