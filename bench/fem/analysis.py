"""One FEM solve of a bench problem: the analysis every mesher's mesh gets, and its peak stress.

The analysis holds the same objects for every mesher: a CalculiX solver (static, linear),
steel, the 10 mm shell thickness, a fixed constraint on the problem's fixed edge and a force
on its loaded edge.  Constraints refer to the edges of the face object the mesh was made on
(named ``Edge<i>`` there), so a Gmsh mesh and an anisomesh mesh of one sketch get identical
references.  CalculiX runs headless through FEM's ccxtools (``anisomesh.freecad.ccx.solve_ccx``);
the result is the peak nodal von Mises stress (MPa) in the problem's peak discs.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Dict

import numpy as np

from .problems import POISSON_RATIO, THICKNESS, YOUNGS_MODULUS, Problem


#: the CalculiX solver object's settings: a linear static analysis
SOLVER = {"AnalysisType": "static", "GeometricalNonlinearity": "linear", "ThermoMechSteadyState": False,
          "MatrixSolverType": "default", "IterationsControlParameterTimeUse": False}


@dataclass
class Solve:
    """What one solve measured: nodes of the mesh, peak von Mises (MPa) and where (mm), seconds."""

    nodes: int
    peak: float
    peak_at: tuple
    seconds: float


def segment_midpoint(seg: tuple) -> tuple:
    """A point on a segment of :attr:`Problem.segments` (sketch mm, z = 0)."""
    if seg[0] == "line":
        return (0.5 * (seg[1][0] + seg[2][0]), 0.5 * (seg[1][1] + seg[2][1]), 0.0)
    (cx, cy), r = seg[1], seg[2]
    a = 0.5 * (seg[3] + seg[4]) if seg[0] == "arc" else 0.0
    return (cx + r * math.cos(a), cy + r * math.sin(a), 0.0)


def edge_names(face_shape, p: Problem) -> Dict[int, str]:
    """``Edge<i>`` name on ``face_shape`` of every sketch geometry of ``p``."""
    from anisomesh.freecad.face import face_edge_names

    named = face_edge_names(face_shape, {g: segment_midpoint(s) for g, s in enumerate(p.segments)}, 1e-6)
    missing = [g for g, n in named.items() if not n.startswith("Edge")]
    if missing:
        raise ValueError(f"{p.name}: sketch geometry {missing} is no edge of the face")
    return named


def _direction_edge(p: Problem) -> int:
    """A straight sketch geometry parallel to the load direction (FEM takes directions from edges)."""
    dx, dy = p.direction
    for g, s in enumerate(p.segments):
        if s[0] == "line":
            ex, ey = s[2][0] - s[1][0], s[2][1] - s[1][1]
            if abs(ex * dy - ey * dx) <= 1e-9 * math.hypot(ex, ey):
                return g
    raise ValueError(f"{p.name}: no straight edge along the load direction {p.direction}")


def build_analysis(doc, face_obj, mesh_obj, p: Problem):
    """The analysis of ``p`` in ``doc`` around the (already meshed) ``mesh_obj``; returns
    ``(analysis, solver)``.  ``face_obj`` is the Part object the mesh was made on."""
    import ObjectsFem

    from anisomesh.freecad.compat import make_ccx_solver, set_force

    analysis = ObjectsFem.makeAnalysis(doc, "Analysis")
    solver = make_ccx_solver(doc, "CalculiXccxTools")
    for prop, value in SOLVER.items():
        setattr(solver, prop, value)
    material = ObjectsFem.makeMaterialSolid(doc, "Steel")
    material.Material = dict(material.Material, Name="Steel", YoungsModulus=YOUNGS_MODULUS,
                             PoissonRatio=POISSON_RATIO)
    for obj in (solver, ObjectsFem.makeElementGeometry2D(doc, THICKNESS, "Thickness"), material):
        analysis.addObject(obj)
    if mesh_obj not in analysis.Group:
        analysis.addObject(mesh_obj)
    named = edge_names(face_obj.Shape, p)
    fixed = ObjectsFem.makeConstraintFixed(doc, "Fixed")
    fixed.References = [(face_obj, named[p.fixed])]
    analysis.addObject(fixed)
    force = ObjectsFem.makeConstraintForce(doc, "Load")
    force.References = [(face_obj, named[p.loaded])]
    set_force(force, p.force)
    force.Direction = (face_obj, [named[_direction_edge(p)]])
    force.Reversed = False
    doc.recompute()
    d = force.DirectionVector
    if d.x * p.direction[0] + d.y * p.direction[1] < 0:
        force.Reversed = True
        doc.recompute()
    analysis.addObject(force)
    doc.recompute()
    return analysis, solver


def solve(doc, analysis, solver, mesh_obj, p: Problem, work: str, ccx: str) -> Solve:
    """Run CalculiX on ``analysis`` in the existing, empty folder ``work``; the peak von Mises
    stress in ``p``'s peak discs."""
    from anisomesh.freecad.ccx import solve_ccx

    started = time.perf_counter()
    res = solve_ccx(analysis, solver, work, ccx).result
    nodes = res.Mesh.FemMesh.Nodes
    ids = list(res.NodeNumbers)
    xy = np.array([[nodes[i].x, nodes[i].y] for i in ids])
    vm = np.asarray(res.vonMises, dtype=float)
    inside = p.in_peak_region(xy)
    k = int(np.flatnonzero(inside)[np.argmax(vm[inside])])
    return Solve(int(mesh_obj.FemMesh.NodeCount), float(vm[k]), (float(xy[k, 0]), float(xy[k, 1])),
                 time.perf_counter() - started)
