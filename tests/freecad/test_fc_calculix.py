"""End to end with a real solver: plate with a hole in tension, meshed by anisomesh with a
boundary layer around the hole, solved by CalculiX through FreeCAD FEM's ccxtools.

Plate W = 200 mm wide, L = 400 mm long, hole d = 50 mm, shell thickness t = 10 mm; left edge
fixed, tension F on the right edge.  Net-section stress sigma_net = F / ((W - d) t); Heywood's
net-section factor Kt = 2 + (1 - d/W)^3; the peak axial stress at the hole must match
Kt * sigma_net within 5%.
"""
from __future__ import annotations

import os
import shutil

import numpy as np
import pytest


from anisomesh.freecad import make_mesh_object
from fc_analyses import shell_analysis, tension_constraints
from fc_sketches import rectangle_with_hole

W, L, D, T = 200.0, 400.0, 50.0, 10.0
F = 150000.0                                   # N: sigma_net = 100 MPa


#: anisomesh settings of the plate: coarse far away, a boundary layer around the hole (geometry 4)
PLATE_MESH = dict(h1=25.0, h2=25.0, bl_geometry=[4], bl_normal=2.0, bl_growth=1.3, bl_tangent=5.0,
                  order=2)


def solve_plate(doc, work: str, mesh_options: dict, ccx_binary: str):
    """Build, mesh and solve the plate in ``doc`` with the CalculiX executable ``ccx_binary``;
    returns (mesh object, CalculiX peak sigma_xx at the hole in MPa)."""
    from anisomesh.freecad.ccx import solve_ccx

    sk = rectangle_with_hole(doc, W=W, L=L, d=D)
    analysis, solver = shell_analysis(doc, T)
    # the mesh joins the document's only analysis; boundary layer from the hole (geometry 4)
    mesh = make_mesh_object(sk, **mesh_options)
    assert mesh in analysis.Group
    doc.recompute()
    assert mesh.isValid(), mesh.Status
    face = mesh.Shape.Shape
    left, right = tension_constraints(analysis, mesh, L, F)
    # the loaded and fixed edges carry mesh nodes (nodes lie exactly on the curves)
    assert len(mesh.FemMesh.getNodesByEdge(face.getElement(left))) > 5
    assert len(mesh.FemMesh.getNodesByEdge(face.getElement(right))) > 5

    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    res = solve_ccx(analysis, solver, work, ccx_binary).result     # SolveError without a result
    nodes = res.Mesh.FemMesh.Nodes
    sxx = np.asarray(res.NodeStressXX)
    ids = list(res.NodeNumbers)
    xy = np.array([[nodes[i].x, nodes[i].y] for i in ids])
    near_hole = np.hypot(xy[:, 0] - L / 2, xy[:, 1] - W / 2) < 0.75 * D
    return mesh, float(sxx[near_hole].max())


@pytest.mark.slow
def test_plate_with_hole_peak_stress_matches_heywood(doc, out_dir, ccx_binary):
    mesh, peak = solve_plate(doc, os.path.join(out_dir, "ccx_plate"), PLATE_MESH, ccx_binary)
    sigma_net = F / ((W - D) * T)
    kt = 2.0 + (1.0 - D / W) ** 3
    expected = kt * sigma_net
    err = abs(peak - expected) / expected
    with open(os.path.join(out_dir, "ccx_plate_result.txt"), "w") as fh:
        fh.write(f"nodes {mesh.NodeCount} triangles {mesh.TriangleCount} (tria6), "
                 f"min metric angle {mesh.MinMetricAngle:.2f} deg, meshing {mesh.MeshingTime:.1f} s\n"
                 f"sigma_net {sigma_net:.3f} MPa, Kt {kt:.5f}, expected peak {expected:.3f} MPa, "
                 f"CalculiX peak {peak:.3f} MPa, error {100 * err:.2f} %\n")
    assert err <= 0.05, f"peak {peak:.2f} MPa vs Heywood {expected:.2f} MPa ({100 * err:.1f}%)"
