"""FEM analyses the FreeCAD tests solve: real FEM objects, CalculiX (ccxtools) solver."""
from __future__ import annotations

import ObjectsFem

from anisomesh.freecad import make_mesh_object
from anisomesh.freecad.compat import make_ccx_solver, set_force

from fc_sketches import rectangle_with_hole


def face_edge(shape, predicate) -> str:
    """``Edge<i>`` of the first edge of ``shape`` that ``predicate`` accepts."""
    for i, e in enumerate(shape.Edges):
        if predicate(e):
            return f"Edge{i + 1}"
    raise AssertionError("edge not found")


def tension_constraints(analysis, mesh, L: float, force: float):
    """Fix the face edge at x = 0 of the mesh object's face and pull its edge at x = ``L``
    with ``force`` N along +x (the direction of the bottom edge, y = 0); recomputes.
    Returns the names (``Edge<i>``) of the fixed and the loaded edge."""
    doc = analysis.Document
    face = mesh.Shape.Shape
    left = face_edge(face, lambda e: len(e.Vertexes) == 2 and max(abs(v.X) for v in e.Vertexes) < 1e-9)
    right = face_edge(face, lambda e: len(e.Vertexes) == 2 and max(abs(v.X - L) for v in e.Vertexes) < 1e-9)
    bottom = face_edge(face, lambda e: len(e.Vertexes) == 2 and max(abs(v.Y) for v in e.Vertexes) < 1e-9)
    fixed = ObjectsFem.makeConstraintFixed(doc, "Fixed")
    fixed.References = [(mesh.Shape, left)]
    analysis.addObject(fixed)
    tension = ObjectsFem.makeConstraintForce(doc, "Tension")
    tension.References = [(mesh.Shape, right)]
    set_force(tension, force)
    tension.Direction = (mesh.Shape, [bottom])        # the bottom edge runs along +x
    tension.Reversed = False
    analysis.addObject(tension)
    doc.recompute()
    return left, right


def shell_analysis(doc, thickness: float):
    """An analysis with a static linear CalculiX (ccxtools) solver, a 2-D element geometry of
    ``thickness`` mm (shells) and steel; returns (analysis, solver)."""
    analysis = ObjectsFem.makeAnalysis(doc, "Analysis")
    solver = make_ccx_solver(doc, "CalculiXccxTools")
    solver.AnalysisType = "static"
    solver.GeometricalNonlinearity = "linear"
    solver.ThermoMechSteadyState = False
    solver.MatrixSolverType = "default"
    solver.IterationsControlParameterTimeUse = False
    analysis.addObject(solver)
    analysis.addObject(ObjectsFem.makeElementGeometry2D(doc, thickness, "Thickness"))
    material = ObjectsFem.makeMaterialSolid(doc, "Steel")
    mat = material.Material
    mat.update({"Name": "Steel", "YoungsModulus": "210000 MPa", "PoissonRatio": "0.30"})
    material.Material = mat
    analysis.addObject(material)
    return analysis, solver


def plate_analysis(doc, W: float = 100.0, L: float = 200.0, d: float = 30.0, force: float = 30000.0,
                   thickness: float = 10.0, **mesh_options):
    """A plate ``L`` x ``W`` mm with a centred hole ``d`` in tension: steel shell of
    ``thickness`` mm, left edge fixed, ``force`` N on the right edge along +x.  The anisomesh
    mesh object (``mesh_options``, e.g. ``h1=20, h2=20, order=2``) is meshed.  Returns
    (analysis, mesh object)."""
    sk = rectangle_with_hole(doc, W=W, L=L, d=d)
    analysis, _ = shell_analysis(doc, thickness)
    mesh = make_mesh_object(sk, **mesh_options)
    doc.recompute()
    tension_constraints(analysis, mesh, L, force)
    return analysis, mesh
