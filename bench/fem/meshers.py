"""The mesher settings of the FEM bench and how each meshes a problem at one size.

A :class:`Setting` names a mesher used as a FreeCAD user uses it, and the series of sizes it
runs at (``sizes(problem)``: tuples of lengths in mm, coarse to fine, in steps of sqrt 2):

* ``gmsh_uniform``: FreeCAD's Gmsh mesh object (``ObjectsFem.makeMeshGmsh``) with only the
  maximum size set (its defaults otherwise: 2nd order, curvature sizing on);
* ``gmsh_region``: the same with the base size kept and a mesh region
  (``ObjectsFem.makeMeshRegion``) on the feature edges, its size refined;
* ``anisomesh_iso``: anisomesh's mesh object with one isotropic size, curvature sizes off;
* ``anisomesh_curvature``: the same with its default curvature sizes (12 elements per turn,
  as FEM's Gmsh object);
* ``anisomesh_region``: anisomesh's mesh object at the base size with a mesh region on the
  feature curves, its size refined (as ``gmsh_region``);
* ``anisomesh_bl``: anisomesh's mesh object at the base size with its boundary layer on the
  feature curves (first layer a quarter of the tangential size, growth 1.2), refined.

* ``anisomesh_adapt``: anisomesh's mesh object at the base size, adapted to the CalculiX
  von Mises field by :func:`anisomesh.freecad.adapt_analysis` (:data:`ADAPT_ITERATIONS`
  adaptations with its defaults, every mesh verified there) for a series of target node
  counts; its "mesh s" is the whole loop's meshing, its "solve s" all its solves;
* ``anisomesh_adapt_field``: the same without the peak goal (``peak_weight=0``: the error
  of the whole von Mises field weighed alike, the adaptive loop as it was before the goal).

The region and boundary-layer settings keep the mesh object's default curvature sizes.

Gmsh meshes the ``Part::Face`` of the sketch (FreeCAD's "face from sketch", bullseye face
maker); anisomesh meshes the sketch, and its mesh object links the same kind of face.  Every
anisomesh mesh is checked with :func:`anisomesh.verify` before it is solved.
"""
from __future__ import annotations

import functools
import os
import shutil
import time
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Tuple

from .analysis import edge_names
from .problems import Problem

#: refinement steps of every series: sizes shrink by sqrt 2 per step
STEPS = 8
BL_NORMAL_SHARE = 0.25
BL_GROWTH = 1.2
#: mesh region / boundary layer sizes, as fractions of the feature radius, before refining
FEATURE_SHARE = 0.4
ADAPT_ITERATIONS = 3
#: target node counts of the adaptive series: steps of sqrt 2, as the size series
ADAPT_TARGETS = (700, 1000, 1400, 2000, 2800, 4000, 5600, 8000)


@dataclass
class Meshed:
    """A mesh object in a document: the object, the Part object FEM constraints refer to, the
    node count, meshing seconds, the :func:`anisomesh.verify` figures (anisomesh only), and
    the seconds of the solves made before the bench's own (the adaptive loop's)."""

    mesh_obj: object
    face_obj: object
    nodes: int
    seconds: float
    verified: Dict
    solve_seconds: float = 0.0


def refined(size: float, steps: int = STEPS) -> List[float]:
    """``size`` and ``steps - 1`` refinements by sqrt 2."""
    return [size * 2.0 ** (-0.5 * k) for k in range(steps)]


def gmsh_binary() -> str:
    """Debian's gmsh (``/usr/bin/gmsh``, the ``gmsh`` package) if installed, else ``gmsh`` on
    PATH; FileNotFoundError when there is none (the bench's prerequisite)."""
    for path in ("/usr/bin/gmsh", shutil.which("gmsh")):
        if path and os.access(path, os.X_OK):
            return path
    raise FileNotFoundError("no gmsh binary: install Debian's gmsh (apt-get install gmsh)")


def _face_object(doc, sketch):
    """FreeCAD's face from the sketch (``Part::Face``, bullseye face maker), recomputed."""
    face = doc.addObject("Part::Face", f"{sketch.Name}_Face")
    face.Sources = [sketch]
    doc.recompute()
    return face


def mesh_gmsh(doc, sketch, p: Problem, h_max: float, region: float = 0.0) -> Meshed:
    """FreeCAD's Gmsh mesh object on the sketch's face: maximum size ``h_max``, and when
    ``region`` > 0 a mesh region of that size on ``p.features``."""
    import FreeCAD
    import ObjectsFem
    from femmesh.gmshtools import GmshTools

    prefs = FreeCAD.ParamGet("User parameter:BaseApp/Preferences/Mod/Fem/Gmsh")
    prefs.SetBool("UseStandardGmshLocation", False)
    prefs.SetString("gmshBinaryPath", gmsh_binary())
    face = _face_object(doc, sketch)
    mesh = ObjectsFem.makeMeshGmsh(doc, "GmshMesh")
    setattr(mesh, "Shape" if "Shape" in mesh.PropertiesList else "Part", face)
    mesh.CharacteristicLengthMax = h_max
    mesh.ElementOrder = "2nd"
    if region > 0:
        named = edge_names(face.Shape, p)
        reg = ObjectsFem.makeMeshRegion(doc, mesh, region, "FeatureRegion")
        reg.References = [(face, tuple(named[g] for g in p.features))]
    doc.recompute()
    started = time.perf_counter()
    error = GmshTools(mesh).create_mesh()
    if error:
        raise RuntimeError(f"Gmsh failed on {p.name}: {error}")
    return Meshed(mesh, face, int(mesh.FemMesh.NodeCount), time.perf_counter() - started, {})


def mesh_anisomesh(doc, sketch, p: Problem, **options) -> Meshed:
    """anisomesh's mesh object on the sketch (tria6) with the :class:`MeshSettings` fields
    ``options``; the mesh must pass :func:`anisomesh.verify` (ValueError otherwise)."""
    from anisomesh import verify
    from anisomesh.freecad import make_mesh_object
    from anisomesh.freecad.feature import run
    from anisomesh.freecad.sketch import build_domain

    mesh = make_mesh_object(sketch, "AnisoMesh", analysis=None, order=2, **options)
    mesh.Shape.recompute()          # the face; meshing runs here, not in doc.recompute,
    mesh.Shape.purgeTouched()       # to keep the engine's mesh for verify (and a touched face
    result = run(mesh)              # would have the solver's document recompute remesh)
    mesh.purgeTouched()
    report = verify(result.mesh, build_domain(result.sketch_geometry), result.mesh.metric,
                    min_angle=result.settings.min_angle)
    if not report.ok:
        first = report.failures[0].message if report.failures else ""
        raise ValueError(f"anisomesh mesh of {p.name} fails verify: "
                         + ", ".join(f"{check} x{n}" for check, n in report.counts.items()) + f" ({first})")
    figures = {k: report.figures[k] for k in ("triangles", "points", "angle_min") if k in report.figures}
    return Meshed(mesh, mesh.Shape, int(mesh.FemMesh.NodeCount), float(result.seconds), figures)


@dataclass(frozen=True)
class Setting:
    """A mesher setting: ``sizes(p)`` its series, ``make(doc, sketch, p, size)`` one mesh,
    ``describe(size)`` the size tuple in words."""

    name: str
    label: str
    needs_gmsh: bool
    sizes: Callable[[Problem], List[Tuple[float, ...]]]
    make: Callable[..., Meshed]
    describe: Callable[[Tuple[float, ...]], str]
    #: ``(analysis, solver, meshed, size, ccx, folder)`` run on the analysis before the
    #: bench's own solve (the adaptive loop); None: solve the mesh as made
    prepare: Optional[Callable[..., None]] = None


def adapt(analysis, solver, meshed: Meshed, size: Tuple[float, ...], ccx: str, folder: str,
          peak_weight: Optional[float] = None) -> None:
    """Adapt ``meshed``'s mesh object to the von Mises field: :data:`ADAPT_ITERATIONS` steps
    of :func:`anisomesh.freecad.adapt_analysis` for ``size[0]`` target nodes (its defaults
    otherwise; ``peak_weight`` None: its default, the peak goal).  ``meshed.seconds`` becomes
    the loop's meshing time (every step's derivation, meshing and verification; step 0
    remeshes the start, so the start's own meshing is not counted twice) and
    ``meshed.solve_seconds`` its CalculiX solves."""
    from anisomesh.freecad import adapt_analysis

    goal = {} if peak_weight is None else {"peak_weight": peak_weight}
    history = adapt_analysis(analysis, field="vonMises", target_nodes=int(size[0]), iterations=ADAPT_ITERATIONS,
                             mesh=meshed.mesh_obj, solver=solver, work_dir=folder, ccx_binary=ccx, **goal)
    meshed.nodes = int(meshed.mesh_obj.FemMesh.NodeCount)
    meshed.seconds = sum(s.mesh_seconds for s in history.steps)
    meshed.solve_seconds = sum(s.solve_seconds for s in history.steps)


def _feature(p: Problem) -> List[Tuple[float, float]]:
    return [(p.base_size, h) for h in refined(FEATURE_SHARE * p.feature_radius)]


SETTINGS: Dict[str, Setting] = {s.name: s for s in (
    Setting("gmsh_uniform", "Gmsh uniform", True,
            lambda p: [(h,) for h in refined(p.base_size)],
            lambda doc, sk, p, size: mesh_gmsh(doc, sk, p, size[0]),
            lambda size: f"max size {size[0]:.3g}"),
    Setting("gmsh_region", "Gmsh + mesh region on the feature", True, _feature,
            lambda doc, sk, p, size: mesh_gmsh(doc, sk, p, size[0], size[1]),
            lambda size: f"max size {size[0]:.3g}, region {size[1]:.3g}"),
    Setting("anisomesh_iso", "anisomesh isotropic", False,
            lambda p: [(h,) for h in refined(p.base_size)],
            lambda doc, sk, p, size: mesh_anisomesh(doc, sk, p, h1=size[0], h2=size[0], curvature_per_turn=0),
            lambda size: f"h {size[0]:.3g}"),
    Setting("anisomesh_curvature", "anisomesh + curvature sizes", False,
            lambda p: [(h,) for h in refined(p.base_size)],
            lambda doc, sk, p, size: mesh_anisomesh(doc, sk, p, h1=size[0], h2=size[0]),
            lambda size: f"h {size[0]:.3g}, 12 per turn"),
    Setting("anisomesh_region", "anisomesh + mesh region on the feature", False, _feature,
            lambda doc, sk, p, size: mesh_anisomesh(doc, sk, p, h1=size[0], h2=size[0],
                                                    region_geometry=list(p.features), region_size=size[1]),
            lambda size: f"h {size[0]:.3g}, region {size[1]:.3g}"),
    Setting("anisomesh_adapt", f"anisomesh adaptive, peak goal ({ADAPT_ITERATIONS} steps)", False,
            lambda p: [(float(n),) for n in ADAPT_TARGETS],
            lambda doc, sk, p, size: mesh_anisomesh(doc, sk, p, h1=p.base_size, h2=p.base_size),
            lambda size: f"target {int(size[0])} nodes, {ADAPT_ITERATIONS} adaptations", adapt),
    Setting("anisomesh_adapt_field", f"anisomesh adaptive, no peak goal ({ADAPT_ITERATIONS} steps)", False,
            lambda p: [(float(n),) for n in ADAPT_TARGETS],
            lambda doc, sk, p, size: mesh_anisomesh(doc, sk, p, h1=p.base_size, h2=p.base_size),
            lambda size: f"target {int(size[0])} nodes, {ADAPT_ITERATIONS} adaptations, peak weight 0",
            functools.partial(adapt, peak_weight=0.0)),
    Setting("anisomesh_bl", "anisomesh boundary layer", False, _feature,
            lambda doc, sk, p, size: mesh_anisomesh(
                doc, sk, p, h1=size[0], h2=size[0], bl_geometry=list(p.features),
                bl_tangent=size[1], bl_normal=BL_NORMAL_SHARE * size[1], bl_growth=BL_GROWTH),
            lambda size: f"h {size[0]:.3g}, layer tangent {size[1]:.3g}, "
                         f"first layer {BL_NORMAL_SHARE * size[1]:.3g}"),
)}
