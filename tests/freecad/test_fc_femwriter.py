"""FemMesh writing from a hand-made anisomesh Mesh whose curves are the sketch's Part curves."""
from __future__ import annotations

import math

import numpy as np
import pytest

import FreeCAD
import Part

from anisomesh.mesh import Mesh
from anisomesh.freecad.femwriter import build_femmesh
from anisomesh.freecad.objects import make_face
from anisomesh.freecad.sketch import read_sketch

V = FreeCAD.Vector


def half_disk(doc, placement=None):
    """Sketch: arc of radius 10 over [0, pi] (geometry 0) and its diameter (geometry 1)."""
    sk = doc.addObject("Sketcher::SketchObject", "HalfDisk")
    if placement is not None:
        sk.Placement = placement
    sk.addGeometry(Part.ArcOfCircle(Part.Circle(V(0, 0, 0), V(0, 0, 1), 10), 0.0, math.pi), False)
    sk.addGeometry(Part.LineSegment(V(-10, 0, 0), V(10, 0, 0)), False)
    doc.recompute()
    return sk


def fan_mesh(sg):
    """A fan of 4 triangles around (0, 0), curve edges with their Part parameters."""
    arc, line = sg.curves
    ta = np.linspace(0.0, math.pi, 5)
    pts = np.vstack([arc.point(ta), [[0.0, 0.0]]])
    tri = np.array([[5, 0, 1], [5, 1, 2], [5, 2, 3], [5, 3, 4]])
    edges = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 0]])
    params = np.array([[ta[i], ta[i + 1]] for i in range(4)] + [[0.0, 10.0], [10.0, 20.0]])
    return Mesh(points=pts, triangles=tri, regions=np.zeros(4, np.int64), edges=edges,
                edge_curve=np.array([0, 0, 0, 0, 1, 1]), edge_params=params,
                exempt=np.zeros(4, bool), curves=sg.curves)


@pytest.mark.parametrize("order", [1, 2])
def test_elements_groups_and_curve_nodes(doc, order):
    pl = FreeCAD.Placement(V(5, 6, 7), FreeCAD.Rotation(V(0, 1, 1), 40))
    sk = half_disk(doc, pl)
    sg = read_sketch(sk)
    mesh = fan_mesh(sg)
    fm = build_femmesh(mesh, sg.curve_geo, sg.to_global, order=order)
    n_mid = 9 if order == 2 else 0                     # 9 distinct edges in the fan
    assert fm.NodeCount == 6 + n_mid
    assert fm.FaceCount == 4 and fm.EdgeCount == 6
    assert fm.getElementType(1) == "Face" and len(fm.getElementNodes(1)) == 3 * order
    assert len(fm.getElementNodes(5)) == order + 1      # seg2 / seg3
    names = {fm.getGroupName(g): g for g in fm.Groups}
    assert set(names) == {"Edge1", "Edge1_Nodes", "Edge2", "Edge2_Nodes"}
    arc_nodes = fm.getGroupElements(names["Edge1_Nodes"])
    assert len(arc_nodes) == 5 + (4 if order == 2 else 0)
    assert len(fm.getGroupElements(names["Edge2"])) == 2
    # every arc node (corners and mid-side) lies on the exact arc, in global coordinates
    inv = pl.inverse()
    for nid in arc_nodes:
        p = inv.multVec(fm.Nodes[nid])
        assert abs(p.z) < 1e-12
        assert abs(math.hypot(p.x, p.y) - 10.0) <= 1e-9 * 10.0
    # FEM finds the nodes through the face built from the sketch (what constraints use)
    face = make_face(sk)
    doc.recompute()
    arc_edge = [e for e in face.Shape.Edges if e.Curve.TypeId == "Part::GeomCircle"][0]
    assert sorted(fm.getNodesByEdge(arc_edge)) == sorted(arc_nodes)
    # tria6 faces: corners counter-clockwise, then mid-side nodes of edges 01, 12, 20
    if order == 2:
        nodes = fm.getElementNodes(2)
        c = [np.array(inv.multVec(fm.Nodes[k]))[:2] for k in nodes]
        for i, m in zip(range(3), range(3, 6)):
            a, b = c[i], c[(i + 1) % 3]
            chord_mid = 0.5 * (a + b)
            assert np.linalg.norm(c[m] - chord_mid) < 0.5 * np.linalg.norm(b - a)


def test_written_formats_read_back(doc, tmp_path):
    import Fem
    sk = half_disk(doc)
    sg = read_sketch(sk)
    fm = build_femmesh(fan_mesh(sg), sg.curve_geo, sg.to_global, order=2)
    for suffix in (".unv", ".inp", ".vtk", ".med"):
        path = str(tmp_path / f"m{suffix}")
        fm.write(path)
        back = Fem.read(path)
        assert back.NodeCount == fm.NodeCount and back.FaceCount == 4, suffix
