"""Sketch to FEM mesh end to end: every geometry type, nodes on the exact curves, the same mesh
from Part-backed and numpy curves, and the command line."""
from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

import FreeCAD

import anisomesh
from anisomesh import metric as am
from anisomesh.geometry import CircularArc, Segment
from anisomesh.freecad import mesh_sketch
from anisomesh.freecad.curves import CURVE_TYPES
from anisomesh.freecad.sketch import read_sketch

from fc_sketches import all_types_sketch, lines_arcs_sketch

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
V = FreeCAD.Vector


def group(fm, name):
    ids = {fm.getGroupName(g): g for g in fm.Groups}
    return fm.getGroupElements(ids[name])


@pytest.mark.parametrize("order", [1, 2])
def test_every_geometry_type_meshed_nodes_on_curves(doc, order):
    pl = FreeCAD.Placement(V(100, -20, 5), FreeCAD.Rotation(V(1, 0.5, 0.2), 25))
    sk, geo = all_types_sketch(doc, placement=pl)
    r = mesh_sketch(sk, h1=3.0, h2=3.0, order=order)
    fm = r.femmesh
    assert {c.type_name for c in r.mesh.curves} == set(CURVE_TYPES)
    assert fm.FaceCount == r.mesh.n_triangles > 100
    assert r.min_metric_angle >= 20.0 - 1e-6
    inv = pl.inverse()
    size = float(np.ptp(r.mesh.points, axis=0).max())
    sg = r.sketch_geometry
    worst = 0.0
    for c in sg.curves:
        edges = group(fm, r.edge_names[c.geo_index])
        nodes = group(fm, f"{r.edge_names[c.geo_index]}_Nodes")
        assert len(edges) >= 2 and len(nodes) == len(edges) * order + (0 if c.geometry.isClosed() else 1)
        local = np.array([[q.x, q.y, q.z] for q in (inv.multVec(fm.Nodes[n]) for n in nodes)])
        assert np.abs(local[:, 2]).max() <= 1e-9 * size
        worst = max(worst, float(c.distance(local[:, :2]).max()))
    assert worst <= 1e-9 * size, worst
    # groups are named after the face's own edges (FreeCAD 1.x FEM's convention) and hold
    # exactly the nodes FEM's geometric search finds on those edges (what constraints use)
    from anisomesh.freecad.face import face_of
    face = face_of(sk)
    assert sorted(r.edge_names.values()) == sorted(f"Edge{i + 1}" for i in range(len(face.Edges)))
    for i, e in enumerate(face.Edges):
        assert sorted(group(fm, f"Edge{i + 1}_Nodes")) == sorted(fm.getNodesByEdge(e))
    # the embedded sketch point is a node
    p = fm.Nodes[group(fm, f"Point{geo['Point'] + 1}_Nodes")[0]]
    assert (inv.multVec(p) - V(45, 30, 0)).Length < 1e-9
    # the mesh covers the face: triangle area = face area (chord error only)
    P = r.mesh.points[r.mesh.triangles]
    u, w = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    area = 0.5 * np.abs(u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]).sum()
    assert abs(area - face_of(sk).Area) < 0.01 * face_of(sk).Area


def numpy_curves(sg):
    """The numpy curves of anisomesh.geometry equal to the sketch's lines and circle arcs."""
    out = []
    for c in sg.curves:
        g = c.geometry
        if c.type_name == "LineSegment":
            out.append(Segment((g.StartPoint.x, g.StartPoint.y), (g.EndPoint.x, g.EndPoint.y)))
        else:
            assert c.type_name in ("ArcOfCircle", "Circle") and g.Axis.z > 0
            phi = math.atan2(g.XAxis.y, g.XAxis.x)
            out.append(CircularArc((g.Center.x, g.Center.y), g.Radius, c.t0 + phi, c.t1 + phi))
    return out


def canonical(tri: np.ndarray) -> np.ndarray:
    """Triangles as a sorted list, each rotated to start at its smallest index (keeps orientation)."""
    tri = np.asarray(tri)
    k = np.argmin(tri, axis=1)
    rot = np.stack([tri[np.arange(len(tri)), (k + i) % 3] for i in range(3)], axis=1)
    return rot[np.lexsort(rot.T[::-1])]


def test_part_backed_and_numpy_curves_give_the_same_mesh(doc):
    sk = lines_arcs_sketch(doc)
    sg = read_sketch(sk)
    metric = am.constant(2.5, 1.0, math.radians(20))
    meshes = [anisomesh.generate(anisomesh.Domain(curves), metric)
              for curves in (sg.curves, numpy_curves(sg))]
    a, b = meshes
    assert a.n_points == b.n_points and a.n_triangles == b.n_triangles
    scale = float(np.ptp(a.points, axis=0).max())
    np.testing.assert_allclose(a.points, b.points, atol=1e-9 * scale)
    np.testing.assert_array_equal(canonical(a.triangles), canonical(b.triangles))


def run_cli(args, cwd):
    env = dict(os.environ, PYTHONPATH=REPO)
    return subprocess.run([sys.executable, "-m", "anisomesh.freecad.cli"] + args, cwd=cwd, env=env,
                          capture_output=True, text=True, encoding="utf-8",
                          errors="replace", timeout=300)


def test_cli_meshes_a_saved_document(doc, tmp_path):
    lines_arcs_sketch(doc, name="Outline")
    path = str(tmp_path / "part.FCStd")
    doc.saveAs(path)
    FreeCAD.closeDocument(doc.Name)                  # the command line opens the file itself
    out = run_cli(["mesh", path, "--sketch", "Outline", "--h1", "3", "--h2", "1.5", "--angle", "45",
                   "-o", str(tmp_path / "m.inp"), "-o", str(tmp_path / "m.unv"),
                   "-o", str(tmp_path / "m.vtk"), "-o", str(tmp_path / "m.med")], tmp_path)
    assert out.returncode == 0, out.stderr
    for s in ("inp", "unv", "vtk", "med"):
        assert (tmp_path / f"m.{s}").stat().st_size > 1000
    import Fem
    inp = Fem.read(str(tmp_path / "m.unv"))
    d2 = FreeCAD.openDocument(path)
    try:
        objs = [o for o in d2.Objects if o.TypeId == "Fem::FemMeshObjectPython"]
        assert len(objs) == 1 and objs[0].Status.startswith("OK")
        assert objs[0].FemMesh.NodeCount == inp.NodeCount and abs(objs[0].Angle.Value - 45) < 1e-9
    finally:
        FreeCAD.closeDocument(d2.Name)
    bad = run_cli(["mesh", path, "--sketch", "Outline", "--h1-expr", "2 +", "--size-mode", "Expressions"], tmp_path)
    assert bad.returncode == 2 and "error:" in bad.stderr
    missing = run_cli(["mesh", path, "--sketch", "NoSuchSketch"], tmp_path)
    assert missing.returncode == 2 and "no sketch named 'NoSuchSketch'" in missing.stderr


def test_cli_exit_codes_follow_the_core_cli(doc, tmp_path):
    """2 for input refused before meshing, 3 when meshing itself failed, as ``python -m
    anisomesh`` (EXIT_INPUT, EXIT_VERIFY); the document keeps its previous mesh."""
    from anisomesh.__main__ import EXIT_INPUT, EXIT_VERIFY
    lines_arcs_sketch(doc, name="Outline")
    path = str(tmp_path / "part.FCStd")
    doc.saveAs(path)
    FreeCAD.closeDocument(doc.Name)
    args = ["mesh", path, "--sketch", "Outline", "--h1", "3", "--h2", "1.5", "--order", "1"]
    # the metric asks for ~390 triangles (~195 sites); min angle 34 deg needs ~600 sites
    stalled = run_cli(args + ["--min-angle", "34", "--max-sites", "250"], tmp_path)
    assert stalled.returncode == EXIT_VERIFY, stalled.stderr
    assert "refinement reached max_sites=250" in stalled.stderr
    refused = run_cli(args + ["--max-sites", "100"], tmp_path)     # the estimate is above the budget
    assert refused.returncode == EXIT_INPUT and "more than max_sites=100" in refused.stderr


def test_cli_example(tmp_path):
    out = run_cli(["example", "--out", str(tmp_path)], tmp_path)
    assert out.returncode == 0, out.stderr
    for s in ("FCStd", "inp", "unv", "png"):
        assert (tmp_path / f"example.{s}").stat().st_size > 1000


FREECADCMD_SCRIPT = '''
import json, math, os
import FreeCAD, Part
from anisomesh.freecad import mesh_sketch
V = FreeCAD.Vector
doc = FreeCAD.newDocument("cmd")
sk = doc.addObject("Sketcher::SketchObject", "Sketch")
pts = [V(0, 0, 0), V(30, 0, 0), V(30, 12, 0), V(0, 12, 0)]
for i in range(4):
    sk.addGeometry(Part.LineSegment(pts[i], pts[(i + 1) % 4]), False)
sk.addGeometry(Part.Circle(V(15, 6, 0), V(0, 0, 1), 3), False)
doc.recompute()
r = mesh_sketch(sk, h1=2.0, h2=1.0, angle=0.0)
r.write(os.environ["ANISOMESH_OUT"] + ".inp")
with open(os.environ["ANISOMESH_OUT"] + ".json", "w") as fh:
    json.dump({"nodes": r.femmesh.NodeCount, "faces": r.femmesh.FaceCount,
               "addon_on_path": any(p.rstrip("/").endswith("Mod/anisomesh") for p in __import__("sys").path)}, fh)
'''


def test_freecadcmd_runs_mesh_sketch(tmp_path, user_home):
    import json
    import shutil
    if shutil.which("freecadcmd") is None:
        pytest.skip("freecadcmd is not installed")
    script = tmp_path / "run.py"
    script.write_text(FREECADCMD_SCRIPT)
    base = str(tmp_path / "cmd")
    env = dict(os.environ, FREECAD_USER_HOME=user_home, ANISOMESH_OUT=base)
    proc = subprocess.run(["freecadcmd", str(script)], env=env, capture_output=True, text=True,
                          encoding="utf-8", errors="replace",
                          timeout=300)
    assert os.path.exists(base + ".json"), proc.stdout[-2000:] + proc.stderr[-2000:]
    with open(base + ".json", encoding="utf-8") as fh:
        r = json.load(fh)
    assert r["addon_on_path"] and r["faces"] > 50 and os.path.getsize(base + ".inp") > 1000


def test_sketch_with_an_end_gap_below_the_join_tolerance_meshes(doc):
    """A sketch whose corner misses by 1e-8 (solver round-off; the join tolerance is 1e-7 of
    the diagonal) is joined by the Domain, which then holds a moved view of the curve: the
    mesh still maps every curve to its sketch geometry and its nodes lie on the joined curves."""
    import Part
    sk = doc.addObject("Sketcher::SketchObject", "Gap")
    corners = [V(0, 0, 0), V(40, 0, 0), V(40, 20, 0), V(0, 20, 0)]
    for i in range(4):
        end = corners[(i + 1) % 4] + (V(0, 1e-8, 0) if i == 3 else V(0, 0, 0))
        sk.addGeometry(Part.LineSegment(corners[i], end), False)
    doc.recompute()
    r = mesh_sketch(sk, h1=4.0, h2=4.0, order=1)
    assert sorted(r.curve_geo) == [0, 1, 2, 3]
    assert sorted(r.edge_names.values()) == ["Edge1", "Edge2", "Edge3", "Edge4"]
    assert r.min_metric_angle >= 20.0 - 1e-6
    from anisomesh.verify import verify
    assert verify(r.mesh, anisomesh.Domain(r.sketch_geometry.curves), r.mesh.metric).ok
