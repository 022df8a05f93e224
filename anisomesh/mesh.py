"""The result of meshing: a triangulation whose curve nodes lie exactly on the input curves.

Conventions: ``points`` are (x, y) in the domain's plane; ``triangles`` are counter-clockwise
index triples into ``points``; curve edges are listed in curve direction (increasing
parameter), each with the input curve's index and the parameters of both ends, so that
second-order nodes and FEM edge groups can be placed on the exact curve.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np


@dataclass
class Mesh:
    """A triangle mesh of a :class:`anisomesh.Domain`.

    Attributes
    ----------
    points : (N, 2) float64
    triangles : (M, 3) int64, counter-clockwise
    regions : (M,) int64, region id of each triangle (``Domain.regions`` order)
    edges : (E, 2) int64, curve edges as point index pairs, in curve direction
    edge_curve : (E,) int64, index of the input curve each curve edge lies on
    edge_params : (E, 2) float64, curve parameters of ``edges[:, 0]`` and ``edges[:, 1]``
    exempt : (M,) bool, triangles exempt from the angle bound (small input angles)
    curves : the input curves (``Domain.curves``), used to place nodes on them
    stats : figures of the run (counts, timings, angles)
    metric : the metric the mesh was made for (the input metric after clamping and
        gradation); verify against it: ``verify(mesh, domain, mesh.metric)``
    """

    points: np.ndarray
    triangles: np.ndarray
    regions: np.ndarray
    edges: np.ndarray
    edge_curve: np.ndarray
    edge_params: np.ndarray
    exempt: np.ndarray
    curves: Sequence[Any] = field(default_factory=list)
    stats: Dict[str, Any] = field(default_factory=dict)
    metric: Any = None

    @property
    def n_points(self) -> int:
        return int(len(self.points))

    @property
    def n_triangles(self) -> int:
        return int(len(self.triangles))

    def curve_nodes(self, curve: int) -> np.ndarray:
        """Point indices of the nodes on input curve ``curve``, sorted by parameter."""
        sel = self.edge_curve == curve
        e, p = self.edges[sel], self.edge_params[sel]
        order = np.argsort(p[:, 0], kind="stable")
        if not len(order):
            return np.zeros(0, dtype=np.int64)
        return np.concatenate([e[order, 0], e[order[-1:], 1]])

    def to_tria6(self) -> Tuple[np.ndarray, np.ndarray]:
        """Second-order mesh: ``(points6, triangles6)``.

        ``triangles6[k] = (c0, c1, c2, m01, m12, m20)``: corners, then mid-side nodes in edge
        order (the FEM/Calculix tria6 convention).  Mid-side nodes of curve edges are
        ``curve.point`` at the middle parameter, i.e. exactly on the curve; the others are
        straight-edge midpoints.  The first ``N`` points are the corner points unchanged.
        """
        tri = self.triangles
        n = len(self.points)
        pairs = np.stack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]], axis=1).reshape(-1, 2)
        key = np.sort(pairs, axis=1)
        uniq, inverse = np.unique(key, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        mids = 0.5 * (self.points[uniq[:, 0]] + self.points[uniq[:, 1]])
        if len(self.edges):
            ckey = np.sort(self.edges, axis=1)
            # locate each curve edge in the unique edge list
            lookup = {(int(a), int(b)): i for i, (a, b) in enumerate(uniq)}
            for k, (a, b) in enumerate(ckey):
                i = lookup.get((int(a), int(b)))
                if i is None:
                    continue
                curve = self.curves[int(self.edge_curve[k])]
                tm = 0.5 * (self.edge_params[k, 0] + self.edge_params[k, 1])
                mids[i] = np.asarray(curve.point(tm), dtype=float)
        points6 = np.vstack([self.points, mids])
        mid_ids = (n + inverse).reshape(-1, 3)
        return points6, np.hstack([tri, mid_ids]).astype(np.int64)

    def save(self, path: str | os.PathLike) -> None:
        """Write the mesh; the format follows the suffix.

        ``.npz``: arrays ``points``, ``triangles`` (plus ``regions``, ``edges``,
        ``edge_curve``, ``edge_params``); ``.vtk``: legacy ASCII VTK written here (no
        dependency; triangles with a ``region`` cell field); ``.vtu``, ``.msh`` and any
        other suffix meshio knows: through meshio.
        """
        path = os.fspath(path)
        if path.endswith(".npz"):
            np.savez(path, points=self.points, triangles=self.triangles, regions=self.regions,
                     edges=self.edges, edge_curve=self.edge_curve, edge_params=self.edge_params)
            return
        if path.endswith(".vtk"):
            self._save_legacy_vtk(path)
            return
        try:
            import meshio
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise ImportError(f"writing {os.path.basename(path)} needs meshio "
                              "(pip install meshio); .npz needs nothing") from exc
        pts3 = np.hstack([self.points, np.zeros((len(self.points), 1))])
        cells: List[Tuple[str, np.ndarray]] = [("triangle", self.triangles)]
        data = {"region": [self.regions.astype(np.int64)]}
        if path.endswith(".msh"):
            meshio.write(path, meshio.Mesh(pts3, cells, cell_data={"gmsh:physical": [self.regions + 1],
                                                                  "gmsh:geometrical": [self.regions + 1]}),
                         file_format="gmsh22", binary=False)
        else:
            meshio.write(path, meshio.Mesh(pts3, cells, cell_data=data))

    def _save_legacy_vtk(self, path: str) -> None:
        """Legacy ASCII VTK unstructured grid of the triangles, with the region per cell."""
        n, m = len(self.points), len(self.triangles)
        with open(path, "w", encoding="ascii") as f:
            f.write("# vtk DataFile Version 3.0\nanisomesh triangle mesh\nASCII\nDATASET UNSTRUCTURED_GRID\n")
            f.write(f"POINTS {n} double\n")
            np.savetxt(f, np.hstack([self.points, np.zeros((n, 1))]), fmt="%.17g")
            f.write(f"CELLS {m} {4 * m}\n")
            np.savetxt(f, np.hstack([np.full((m, 1), 3), self.triangles]), fmt="%d")
            f.write(f"CELL_TYPES {m}\n")
            np.savetxt(f, np.full((m, 1), 5), fmt="%d")
            f.write(f"CELL_DATA {m}\nSCALARS region int 1\nLOOKUP_TABLE default\n")
            np.savetxt(f, self.regions.reshape(-1, 1), fmt="%d")
