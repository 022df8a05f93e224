"""Scripted meshing of a sketch: :func:`mesh_sketch`.

Works in the FreeCAD GUI, under ``freecadcmd`` and in plain Python with FreeCAD importable
(see :mod:`anisomesh.freecad.locate`).  No document object is needed; the document object of
:mod:`anisomesh.freecad.feature` calls this same function on recompute.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Callable, Dict, List, Optional

import numpy as np


from ..geometry.base import Joined
from ..mesh import Mesh
from .face import face_edge_names, face_of
from .femwriter import build_femmesh
from .quality import min_metric_angle
from .settings import MeshSettings
from .sketch import SketchError, SketchGeometry, build_domain, read_sketch

#: FemMesh.write formats (by suffix) that :meth:`SketchMesh.write` accepts.
WRITE_SUFFIXES = (".unv", ".inp", ".vtk", ".vtu", ".med", ".dat", ".z88")


@dataclass
class SketchMesh:
    """The result of :func:`mesh_sketch`.

    ``mesh`` is the 2-D first-order mesh in sketch coordinates (``mesh.curves`` evaluate the
    Part geometry); ``femmesh`` the ``Fem.FemMesh`` in global coordinates (order as asked);
    ``curve_geo[k]`` the sketch geometry index of ``mesh.curves[k]``; ``seconds`` the wall time
    of meshing; ``metric`` the settings' metric, before the engine clamps and grades it into
    ``mesh.metric``; ``min_metric_angle`` in degrees, measured in ``mesh.metric``, the metric
    the angle guarantee holds in (see :mod:`anisomesh.freecad.quality`);
    ``edge_names[g]`` the name of the FEM groups of sketch geometry ``g`` (``Edge<i>`` after
    the face edge it lies on, ``SketchEdge<g+1>`` inside the face).
    """

    mesh: Mesh
    femmesh: "object"
    sketch_geometry: SketchGeometry
    settings: MeshSettings
    curve_geo: List[int]
    metric: Callable
    seconds: float
    min_metric_angle: float
    edge_names: Dict[int, str]

    def write(self, path: str) -> None:
        """Write the FEM mesh through ``FemMesh.write``; the format follows the suffix
        (``.unv``, ``.inp``, ``.vtk``, ``.vtu``, ``.med``, ``.dat``, ``.z88``)."""
        write_femmesh(self.femmesh, path)


def write_femmesh(femmesh, path: str) -> None:
    """``femmesh.write(path)`` after checking the suffix is one FemMesh can write."""
    if not str(path).lower().endswith(WRITE_SUFFIXES):
        raise ValueError(f"cannot write {path!r}: the suffix must be one of {', '.join(WRITE_SUFFIXES)}")
    femmesh.write(str(path))


def _curve_geo(mesh: Mesh) -> List[int]:
    """Sketch geometry index of each of ``mesh.curves``: the Domain keeps the input curves,
    or a :class:`~anisomesh.geometry.base.Joined` view of one whose end it moved onto a vertex
    (a sketch end gap below the join tolerance)."""
    out = []
    for k, c in enumerate(mesh.curves):
        if isinstance(c, Joined):
            c = c.curve
        if not hasattr(c, "geo_index"):
            raise SketchError(f"mesh curve {k} ({c!r}) is not a sketch curve")
        out.append(int(c.geo_index))
    return out


def _point_nodes(mesh: Mesh, sg: SketchGeometry) -> List[int]:
    """Mesh point index of each non-construction sketch point (they are mesh sites)."""
    P = np.asarray(mesh.points)
    return [int(np.argmin(np.hypot(*(P - p).T))) for p in sg.points]


def _edge_names(sketch, mesh: Mesh, curve_geo: List[int], sg: SketchGeometry) -> Dict[int, str]:
    """FEM group name per sketch geometry: ``Edge<i>`` after the edge of the sketch's face
    (:func:`anisomesh.freecad.face.face_of`, the shape of the mesh object's ``Shape`` link) that
    it lies on, so that groups and FEM constraint references agree (FreeCAD 1.x's own meshers
    name their groups so); ``SketchEdge<g+1>`` for curves inside the face."""
    face = face_of(sketch)
    mid = {g: sg.to_global(c.point(np.array([0.5 * (c.t0 + c.t1)])))[0]
           for c, g in zip(mesh.curves, curve_geo)}
    size = float(np.ptp(np.asarray(mesh.points), axis=0).max())
    return face_edge_names(face, mid, 1e-6 * size + 1e-7)


@dataclass
class ComputedMesh:
    """What :func:`compute_mesh` returns: the engine's mesh, the settings' metric, and when
    meshing started (``time.perf_counter``), so that ``SketchMesh.seconds`` spans both phases."""

    mesh: Mesh
    metric: Callable
    started: float


def compute_mesh(sg: SketchGeometry, settings: MeshSettings,
                 progress: Optional[Callable[[float, str], Optional[bool]]] = None,
                 metric: Optional[Callable] = None) -> ComputedMesh:
    """The long part of meshing a sketch: its Domain, its metric and :func:`anisomesh.generate`.

    ``metric`` (a callable (M, 2) sketch points -> (M, 2, 2)), when given, is the base metric in
    place of the one the size mode of ``settings`` describes; the local sizes of ``settings``
    (curvature, mesh regions, boundary layer) are intersected with it
    (:meth:`~anisomesh.freecad.settings.MeshSettings.metric`).

    Touches no document: it only evaluates the curves of ``sg``, which own copies of the
    sketch's Part geometry (``sketch.Geometry`` hands out copies), so a worker thread may run
    it while the GUI thread goes on (:mod:`anisomesh.freecad.background`).
    """
    from ..engine import generate

    started = time.perf_counter()
    domain = build_domain(sg)
    metric = settings.metric(sg, base=metric)
    mesh = generate(domain, metric, min_angle=float(settings.min_angle),
                    gradation=settings.gradation_arg, max_sites=int(settings.max_sites),
                    progress=progress)
    return ComputedMesh(mesh, metric, started)


def finish_mesh(sketch, sg: SketchGeometry, settings: MeshSettings, computed: ComputedMesh) -> SketchMesh:
    """The FEM side of meshing a sketch: FEM group names after the sketch's face and the
    ``Fem.FemMesh``.  Reads the sketch's shape and builds FreeCAD objects: run it in the
    thread that owns the document (the GUI thread)."""
    mesh = computed.mesh
    curve_geo = _curve_geo(mesh)
    edge_names = _edge_names(sketch, mesh, curve_geo, sg)
    femmesh = build_femmesh(mesh, curve_geo, sg.to_global, order=settings.order,
                            point_geo=sg.point_geo, point_nodes=_point_nodes(mesh, sg),
                            edge_names=edge_names)
    seconds = time.perf_counter() - computed.started
    return SketchMesh(mesh, femmesh, sg, settings, curve_geo, computed.metric, seconds,
                      min_metric_angle(mesh, mesh.metric), edge_names)


def mesh_sketch(sketch, settings: Optional[MeshSettings] = None,
                progress: Optional[Callable[[float, str], Optional[bool]]] = None,
                metric: Optional[Callable] = None, **options) -> SketchMesh:
    """Mesh a ``Sketcher::SketchObject`` anisotropically; returns a :class:`SketchMesh`.

    ``settings`` (a :class:`MeshSettings`) and/or keyword ``options`` (its field names, e.g.
    ``h1=5, h2=1, angle=30, bl_geometry=[4], bl_normal=0.5, order=2``) choose the metric and
    quality; keywords override ``settings``.  ``progress(fraction, message)`` is passed to
    :func:`anisomesh.generate`; returning False cancels (``anisomesh.errors.Cancelled``).
    ``metric``: any metric callable ``(M, 2) -> (M, 2, 2)`` in sketch coordinates (mm), e.g.
    one of :mod:`anisomesh.metric` or the ``NodalMetric`` of a FEM result; it replaces the
    base metric of the size mode, while the local sizes (curvature, mesh regions, boundary
    layer) are intersected with it and ``min_angle``, ``gradation``, ``order`` and
    ``max_sites`` still apply (pass ``curvature_per_turn=0`` for that metric alone).
    The phases: :func:`~anisomesh.freecad.sketch.read_sketch`, :func:`compute_mesh` (no
    document access), :func:`finish_mesh`.

    Raises :class:`~anisomesh.freecad.sketch.SketchError` for sketch problems (naming the
    geometry index), and the engine's errors (:mod:`anisomesh.errors`) otherwise.

    Example (``freecadcmd`` or Python with FreeCAD importable)::

        import FreeCAD
        from anisomesh.freecad import mesh_sketch
        doc = FreeCAD.openDocument("plate.FCStd")
        result = mesh_sketch(doc.getObject("Sketch"), h1=4, h2=4, bl_geometry=[4],
                             bl_normal=0.3, bl_growth=1.2, bl_tangent=2)
        result.write("plate.inp")
    """
    base = settings or MeshSettings()
    settings = replace(base, **options) if options else base
    sg = read_sketch(sketch)
    return finish_mesh(sketch, sg, settings, compute_mesh(sg, settings, progress, metric))
