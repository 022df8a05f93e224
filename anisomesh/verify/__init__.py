"""The independent checks a finished mesh must pass (docs/design.md section 4).

``verify(mesh, domain, metric, min_angle=20.0)`` recomputes everything from the mesh arrays,
the exact curves and the metric: it shares no code with the engine except the all-roots
Voronoi vertex solver (:mod:`anisomesh.voronoi.conic`).  It *reports*: a broken mesh gives a
:class:`Report` with ``ok == False`` and a list of :class:`Failure`, never an exception.

Layout: :mod:`.topology` validates the input and builds the shared, read-only
:class:`~.topology.Topology` once; each check is a function of it (plus what it needs of the
mesh, domain, metric, options and the exact nearest-site search :class:`SiteIndex`) that
writes into the :class:`Report` (:mod:`.report`):

- ``input.*`` (:mod:`.topology`): array shapes, indices and finiteness; the metric SPD.
- ``triangulation.*`` (:mod:`.triangulation`): orientation, degeneracy, duplicates, manifold
  edges, boundary edges on curves, points, total and per-region area.
- ``curves.*`` (:mod:`.curves`): nodes on the exact curves, curve edges in the triangulation,
  chains, domain vertices; ``curves.encroached`` (:mod:`.encroachment`).
- ``delaunay.*`` (:mod:`.delaunay`): Voronoi vertices and wedges.
- ``quality.*`` (:mod:`.quality`): metric angles, exemptions, the small-corner floor; and the
  edge figures.

Distances: site w measures ``d_w(q)^2 = (q - w)^T M_w (q - w)`` with ``M_w = metric(w)``.
"Nearest" ties are accepted within 1e-9 relative (``TIE``): a site w is closer than r when
``d_w < r (1 - 1e-9)``.
"""
from __future__ import annotations

import time
from typing import Any, Callable, Optional

import numpy as np

from .curves import check_curves
from . import delaunay
from .encroachment import check_encroachment
from .quality import check_quality, edge_figures
from .report import MAX_STORED, Failure, Report, jsonable
from .sites import SiteIndex
from .tensors import TIE
from .topology import Options, Topology, build_topology
from .triangulation import check_triangulation

__all__ = ["verify", "Report", "Failure", "SiteIndex", "Options", "Topology", "TIE", "MAX_STORED"]


def verify(mesh, domain, metric, min_angle: float = 20.0, *, check_delaunay: bool = True) -> Report:
    """Check ``mesh`` against ``domain`` and ``metric`` (docs/design.md section 4); never raises.

    Parameters
    ----------
    mesh : :class:`anisomesh.mesh.Mesh`
    domain : :class:`anisomesh.Domain` the mesh was made for.
    metric : callable ``(N, 2) points -> (N, 2, 2)`` SPD tensors.
    min_angle : degrees; every angle measured in each vertex metric must reach it (except the
        small-input-angle exemptions).
    check_delaunay : run the anisotropic Delaunay and wedge checks (the costly part).

    Returns
    -------
    :class:`Report`; ``report.ok`` is True when every check passed.  Figures: ``triangles``,
    ``points``, ``angle_min``/``angle_p1``/``angle_mean`` (per triangle the smallest angle
    over its three vertex metrics, over non-exempt triangles, degrees),
    ``centroid_angle_min``, ``edge_length_mean/p5/p95/share`` (metric length
    ``sqrt(v^T M v)`` with M the mean of the two endpoint tensors; share in
    [1/sqrt 2, sqrt 2]), ``tau_max``, ``exempt``, ``time_<check>_s``, ``mesh_stats``.
    """
    options = Options(float(min_angle), bool(check_delaunay))
    report = Report()
    f = report.figures
    f["triangles"] = int(np.shape(mesh.triangles)[0]) if np.ndim(mesh.triangles) else 0
    f["points"] = int(np.shape(mesh.points)[0]) if np.ndim(mesh.points) else 0
    f["min_angle"] = options.min_angle
    f["mesh_stats"] = jsonable(dict(getattr(mesh, "stats", {}) or {}))

    def run(name: str, fn: Callable[[], Any]) -> Optional[Any]:
        """``fn()`` timed as ``time_<name>_s``; an exception becomes a ``<name>.error`` failure."""
        t = time.perf_counter()
        try:
            return fn()
        except Exception as exc:                                            # noqa: BLE001
            report.add(f"{name}.error", f"the {name} check could not run: {type(exc).__name__}: {exc}")
            return None
        finally:
            f[f"time_{name}_s"] = time.perf_counter() - t

    topo: Optional[Topology] = run("input", lambda: build_topology(mesh, domain, metric, report))
    if topo is None:
        return report
    run("triangulation", lambda: check_triangulation(topo, mesh, domain, report))
    run("curves", lambda: check_curves(topo, domain, report))
    index: Optional[SiteIndex] = run("index", lambda: SiteIndex(topo.P, topo.M))
    if index is not None:
        run("encroachment", lambda: check_encroachment(topo, index, domain, report))
        if options.check_delaunay:
            run("delaunay", lambda: delaunay.check_delaunay(topo, index, domain, report))
    run("quality", lambda: check_quality(topo, mesh, domain, metric, options, report))
    run("figures", lambda: edge_figures(topo, report))
    return report
