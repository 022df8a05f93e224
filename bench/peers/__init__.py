"""Peer adapters: each ``run_*(problem, metric, raw_metric, domain) -> (points, triangles, info)``.

``metric`` is the case's graded metric (what the peers mesh), ``raw_metric`` the metric as the
case defines it (what anisomesh is given, with ``gradation=GRADATION``).  ``info['mesh_s']`` is the
timed part; imports of the peer package happen inside, so a missing peer only loses its row.
"""
from __future__ import annotations

from .anisomesh_peer import run_anisomesh, run_anisomesh_adaptive, run_anisomesh_adaptive_inf
from .gmsh_peers import run_bamg, run_gmsh_default
from .mmg2d_peer import run_mmg2d
from .triangle_peer import run_triangle

MESHERS = {
    "anisomesh": run_anisomesh,
    "bamg": run_bamg,
    "mmg2d": run_mmg2d,
    "gmsh-default": run_gmsh_default,
    "triangle": run_triangle,
    "anisomesh-adaptive": run_anisomesh_adaptive,
    "anisomesh-adaptive-inf": run_anisomesh_adaptive_inf,
}
ANISOTROPIC = ("anisomesh", "bamg", "mmg2d")
#: meshers that adapt to an analytic function (the Hessian cases only; not run by default)
ADAPTIVE = ("anisomesh-adaptive", "anisomesh-adaptive-inf")
