"""Solution-adaptive meshing in FreeCAD FEM with real CalculiX: adapt_analysis end to end,
the stored metric surviving save, purge, reopen and recompute, a failing step, and reading a
result as a field.

The plate (200 x 100 mm, hole 30 mm, shell 10 mm, 30 kN) has net-section stress
30000 / (70 * 10) = 42.86 MPa and Heywood's Kt = 2 + (1 - 0.3)^3 = 2.343, so the peak von Mises
stress at the hole (where sigma_yy = 0) is about 100.4 MPa.
"""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

import FreeCAD

from anisomesh.errors import Cancelled
from anisomesh.freecad.adapt import AdaptError, adapt_analysis
from anisomesh.freecad.result_field import ResultFieldError, read_result_field
from anisomesh.metric.solution import PEAK_POWER

from fc_analyses import plate_analysis

PEAK = 2.343 * 30000.0 / (70.0 * 10.0)          # MPa, Heywood
#: the coarse start: curvature sizes off, so that the start misses the peak by far
COARSE = dict(h1=20.0, h2=20.0, order=2, curvature_per_turn=0)
TARGET = 400                                     # nodes asked of each adapted mesh


def femmesh_arrays(fm):
    """(node ids, node coordinates, face node tuples) of a FemMesh, in id order."""
    nodes = fm.Nodes
    ids = sorted(nodes)
    xyz = np.array([[nodes[i].x, nodes[i].y, nodes[i].z] for i in ids])
    faces = np.array([fm.getElementNodes(f) for f in sorted(fm.Faces)])
    return np.array(ids), xyz, faces


def results_of(doc):
    return [o for o in doc.Objects if o.isDerivedFrom("Fem::FemResultObject")]


def test_mesh_sketch_takes_any_metric_callable(doc):
    import anisomesh.metric as am
    from anisomesh.errors import MetricError
    from anisomesh.freecad import mesh_sketch
    from fc_sketches import lines_arcs_sketch

    sk = lines_arcs_sketch(doc)
    by_settings = mesh_sketch(sk, h1=3.0, h2=1.5, angle=30.0, order=1, curvature_per_turn=0)
    # metric= replaces the size mode's base; the local sizes (curvature: on by default) still apply
    by_metric = mesh_sketch(sk, metric=am.constant(3.0, 1.5, np.radians(30.0)), order=1, curvature_per_turn=0)
    assert np.array_equal(by_settings.mesh.points, by_metric.mesh.points)
    tensor = am.constant(3.0, 1.5, np.radians(30.0)).tensor

    def user_metric(xy):                                 # a plain callable, sketch coordinates
        return np.broadcast_to(tensor * (1.0 + (xy[:, :1, None] > 20.0) * 3.0), (len(xy), 2, 2))

    # a region of the settings intersects the callable: size 1 on the bottom line (y = 0), where
    # the callable's size along x is 2.27
    with_region = mesh_sketch(sk, metric=am.constant(3.0, 1.5, np.radians(30.0)), order=1, curvature_per_turn=0,
                              regions=[([0], 1.0)])
    from anisomesh.freecad.sketch import build_domain
    from anisomesh.verify import verify
    report = verify(with_region.mesh, build_domain(with_region.sketch_geometry), with_region.mesh.metric)
    assert report.ok, report.failures[:3]
    refined = with_region.mesh.points
    bottom = np.sort(refined[np.abs(refined[:, 1]) < 1e-9, 0])
    assert np.diff(bottom).max() < 1.5 and len(refined) > by_metric.mesh.n_points
    graded = mesh_sketch(sk, metric=user_metric, h1=50.0, order=1, curvature_per_turn=0)  # not h1
    right = graded.mesh.points[:, 0] > 20.0
    assert graded.mesh.n_points > by_metric.mesh.n_points and right.sum() > (~right).sum()
    with pytest.raises(MetricError, match="Result"):
        mesh_sketch(sk, size_mode="Result")


def test_adapt_analysis_two_steps_then_save_purge_reopen_recompute(doc, out_dir, ccx_binary, tmp_path):
    analysis, mesh = plate_analysis(doc, **COARSE)
    seen = []
    history = adapt_analysis(analysis, "vonMises", target_nodes=TARGET, iterations=2,
                             work_dir=str(tmp_path / "ccx"), ccx_binary=ccx_binary,
                             progress=lambda f, m: seen.append((f, m)))
    with open(os.path.join(out_dir, "adapt_plate_history.txt"), "w") as fh:
        fh.write(history.table() + f"\nResultMetric JSON: {len(mesh.ResultMetric)} characters\n")
    steps = history.steps
    assert [s.step for s in steps] == [0, 1, 2]
    assert all(s.verified and s.min_metric_angle >= 20.0 - 1e-9 for s in steps)
    assert steps[0].change is None and all(s.change is not None for s in steps[1:])
    # the adapted meshes ask for TARGET nodes; gradation and the angle bound add some
    assert all(0.5 * TARGET <= s.nodes <= 2.5 * TARGET for s in steps[1:]), history.table()
    # adaptation moves the peak towards Heywood's: the coarse start misses it by 25 %, the
    # adapted meshes of about 400 nodes by less than half that (measured: 5.8 % and 7.1 % on
    # FreeCAD 0.20, 11.0 % and 9.2 % on 1.0, whose mid-surface values differ slightly)
    errors = [abs(s.peak - PEAK) / PEAK for s in steps]
    assert errors[0] > 0.2 and max(errors[1:]) < 0.5 * errors[0], (history.table(), errors)
    fractions = [f for f, _ in seen]
    assert fractions == sorted(fractions) and fractions[-1] == pytest.approx(1.0)
    # the mesh object stays in the analysis in Result mode; one result, of the last mesh
    assert mesh in analysis.Group and mesh.SizeMode == "Result" and mesh.Status.startswith("OK")
    assert mesh.NodeCount == steps[-1].nodes == mesh.FemMesh.NodeCount
    (result,) = results_of(doc)
    assert mesh.ResultObject is result
    assert len(read_result_field(result, mesh.Sketch.getGlobalPlacement()).points) == mesh.NodeCount
    ids, xyz, faces = femmesh_arrays(mesh.FemMesh)

    # save, purge the results, reopen: recompute reproduces the mesh from the stored metric
    from femresult.resulttools import purge_results
    purge_results(analysis)
    assert not results_of(doc) and mesh.ResultObject is None
    path, name = str(tmp_path / "adapted.FCStd"), mesh.Name
    doc.saveAs(path)
    FreeCAD.closeDocument(doc.Name)
    reopened = FreeCAD.openDocument(path)
    try:
        again = reopened.getObject(name)
        assert again.SizeMode == "Result" and again.ResultObject is None and again.ResultMetric
        again.touch()
        reopened.recompute()
        assert again.isValid() and again.Status.startswith("OK"), again.Status
        # a document saved before PeakWeight existed (no peak_weight in the stored source, the
        # property added as 0 on restore) keeps meshing from its stored metric
        stored = json.loads(again.ResultMetric)
        assert stored["source"]["peak_weight"] == again.PeakWeight == PEAK_POWER
        del stored["source"]["peak_weight"]
        again.ResultMetric, again.PeakWeight = json.dumps(stored), 0.0
        again.touch()
        reopened.recompute()
        assert again.isValid() and np.array_equal(femmesh_arrays(again.FemMesh)[1], xyz), again.Status
        ids2, xyz2, faces2 = femmesh_arrays(again.FemMesh)
        assert np.array_equal(ids, ids2) and np.array_equal(faces, faces2)
        assert np.array_equal(xyz, xyz2)               # bit for bit
        # the object's other sizes intersect the stored metric: a FEM mesh region on the loaded
        # edge refines it, and without the region the stored metric alone is back, bit for bit
        import ObjectsFem
        from fc_analyses import face_edge
        from test_fc_local_sizes import verified
        right = face_edge(again.Shape.Shape, lambda e: len(e.Vertexes) == 2
                          and max(abs(v.X - 200.0) for v in e.Vertexes) < 1e-9)
        region = ObjectsFem.makeMeshRegion(reopened, again, 2.0, "LoadedEdge")
        region.References = [(again.Shape, right)]
        refined = verified(again).points
        on_edge = np.sort(refined[np.abs(refined[:, 0] - 200.0) < 1e-9, 1])
        assert np.diff(on_edge).max() < 2.0 * 1.5 < np.diff(xyz[np.abs(xyz[:, 0] - 200.0) < 1e-9, 1]).max()
        reopened.removeObject(region.Name)
        assert not again.MeshRegionList
        again.touch()
        reopened.recompute()
        assert np.array_equal(femmesh_arrays(again.FemMesh)[1], xyz)
        # a changed target cannot be derived without a result: the mesh stays, Status says why
        again.TargetNodes = 600
        reopened.recompute()
        assert not again.isValid() and "no FEM result is linked" in again.Status
        assert np.array_equal(femmesh_arrays(again.FemMesh)[1], xyz)
    finally:
        FreeCAD.closeDocument(reopened.Name)


def test_failed_step_keeps_last_mesh_and_result_and_result_field(doc, ccx_binary, tmp_path):
    analysis, mesh = plate_analysis(doc, h1=25.0, h2=25.0, order=2)
    # cancelled while step 1 meshes
    with pytest.raises(AdaptError) as err:
        adapt_analysis(analysis, "vonMises", target_nodes=300, iterations=1,
                       work_dir=str(tmp_path / "ccx"), ccx_binary=ccx_binary,
                       progress=lambda f, m: not m.startswith("step 1: meshing"))
    message = str(err.value)
    assert "step 1" in message and "cancelled" in message and isinstance(err.value.cause, Cancelled)
    assert [s.step for s in err.value.history.steps] == [0]
    assert mesh.FemMesh.NodeCount == err.value.history.steps[0].nodes
    assert mesh.SizeMode == "Constant" and mesh.Status.startswith("Failed") and "step 1" in mesh.Status
    (result,) = results_of(doc)                        # the last good result stays
    assert mesh.ResultObject is result and mesh in analysis.Group

    # the result as nodal values in sketch coordinates: tria6 faces, one column per field
    placement = mesh.Sketch.getGlobalPlacement()
    field = read_result_field(result, placement, "vonMises; DisplacementX")
    assert field.values.shape == (mesh.FemMesh.NodeCount, 2) and field.triangles.shape[1] == 6
    # the points are our mesh's nodes (FreeCAD 0.20: the 2-D result mesh; 1.x: the mid-surface
    # of CalculiX's wedges), within the rounding of the solver's output
    from scipy.spatial import cKDTree
    ours = np.array([[v.x, v.y] for v in mesh.FemMesh.Nodes.values()])
    assert cKDTree(ours).query(field.points)[0].max() < 1e-3
    a, b, c = (field.points[field.triangles[:, i]] for i in range(3))
    assert (np.cross(b - a, c - a) > 0).all()           # counter-clockwise in the sketch
    # a membrane plate: the mid-surface carries the result's extreme values
    assert field.peak() == pytest.approx(max(result.vonMises), rel=1e-3)
    assert field.values[:, 1].max() == pytest.approx(max(v.x for v in result.DisplacementVectors), rel=1e-3)
    tilted = FreeCAD.Placement(FreeCAD.Vector(), FreeCAD.Rotation(FreeCAD.Vector(1, 0, 0), 90))
    with pytest.raises(ResultFieldError, match="sketch's plane"):
        read_result_field(result, tilted, "vonMises")
    with pytest.raises(ResultFieldError, match="nosuchfield.*PrincipalMax.*vonMises"):
        read_result_field(result, placement, "vonMises + nosuchfield")
    with pytest.raises(ResultFieldError, match="constant"):
        read_result_field(result, placement, "0 * vonMises + 3")

    # a second CalculiX solver (the solver framework's): which one to use must be said
    import ObjectsFem
    from anisomesh.freecad.ccx import SolveError, ccx_solver_of
    # (0.20 and 1.0 spell its factory makeSolverCalculix; 1.1 makeSolverCalculiX, Fem::SolverCalculiX)
    make_framework_solver = getattr(ObjectsFem, "makeSolverCalculiX", None) or ObjectsFem.makeSolverCalculix
    analysis.addObject(make_framework_solver(doc, "FrameworkCcx"))
    with pytest.raises(SolveError, match="exactly one CalculiX solver.*holds 2.*FrameworkCcx.*pass solver="):
        ccx_solver_of(analysis)
