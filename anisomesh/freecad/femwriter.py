"""Write an :class:`anisomesh.Mesh` as a ``Fem.FemMesh``.

Nodes are numbered 1..N for the corner points (mesh point ``i`` is node ``i + 1``) and N+1..
for the mid-side nodes of a second-order mesh; they are written in *global* coordinates through
the sketch placement.  Faces are tria3 (``order=1``) or tria6 (``order=2``: corners, then
mid-side nodes in edge order, curve mid-side nodes on the exact curve); they take element ids
1..M.  Curve edges become seg2/seg3 edge elements (ids after the faces), and every sketch
geometry gets an edge group and a node group ``<name>_Nodes``; ``<name>`` is given by the
caller (:func:`anisomesh.freecad.api.mesh_sketch` names them after the edges of the face FEM
constraints refer to, as FreeCAD 1.x's own meshers do), ``Edge<g+1>`` by default.  Every
non-construction sketch point gets a node group ``Point<g+1>_Nodes`` (g: geometry index).
"""
from __future__ import annotations

from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

import FreeCAD  # noqa: F401  (Fem needs FreeCAD imported first)
import Fem

from ..mesh import Mesh


def _mid_lookup(tri: np.ndarray, tri6: np.ndarray, n: int) -> Dict[Tuple[int, int], int]:
    """Map sorted corner pair -> mid-side point index, read off the tria6 connectivity."""
    pairs = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    mids = np.concatenate([tri6[:, 3], tri6[:, 4], tri6[:, 5]])
    key = np.sort(pairs, axis=1)
    return {(int(a), int(b)): int(m) for (a, b), m in zip(key, mids)}


def edge_groups(mesh: Mesh, curve_geo: Sequence[int]) -> Dict[int, np.ndarray]:
    """Curve-edge indices (into ``mesh.edges``) per sketch geometry index."""
    geo = np.asarray(curve_geo, dtype=np.int64)[mesh.edge_curve] if len(mesh.edges) else np.zeros(0, np.int64)
    return {int(g): np.flatnonzero(geo == g) for g in sorted(set(int(x) for x in geo))}


def build_femmesh(mesh: Mesh, curve_geo: Sequence[int], to_global, order: int = 2,
                  point_geo: Sequence[int] = (), point_nodes: Optional[Sequence[int]] = None,
                  edge_names: Optional[Dict[int, str]] = None) -> "Fem.FemMesh":
    """A ``Fem.FemMesh`` of ``mesh``.

    ``curve_geo[k]`` is the sketch geometry index of ``mesh.curves[k]``; ``to_global`` maps
    (n, 2) sketch points to (n, 3) global points; ``order`` is 1 (tria3/seg2) or 2
    (tria6/seg3).  ``point_nodes[j]`` is the mesh point index of sketch point ``point_geo[j]``.
    ``edge_names[g]`` names the groups of sketch geometry ``g`` (default ``Edge<g+1>``).
    """
    if order not in (1, 2):
        raise ValueError(f"element order must be 1 or 2, not {order!r}")
    tri = np.asarray(mesh.triangles, dtype=np.int64)
    n = mesh.n_points
    if order == 2:
        pts, tri6 = mesh.to_tria6()
        faces = tri6
        mids = _mid_lookup(tri, tri6, n)
    else:
        pts, faces, mids = np.asarray(mesh.points, dtype=float), tri, {}
    xyz = to_global(pts)
    fm = Fem.FemMesh()
    for i, (x, y, z) in enumerate(xyz.tolist()):
        fm.addNode(x, y, z, i + 1)
    for k, f in enumerate((faces + 1).tolist()):
        fm.addFace(f, k + 1)
    eid = len(faces)
    edge_ids = np.zeros(len(mesh.edges), dtype=np.int64)
    edge_nodes: List[List[int]] = []
    for k, (a, b) in enumerate(np.asarray(mesh.edges, dtype=np.int64).tolist()):
        nodes = [a, b]
        if order == 2:
            nodes.append(mids[(min(a, b), max(a, b))])
        eid += 1
        fm.addEdge([v + 1 for v in nodes], eid)
        edge_ids[k] = eid
        edge_nodes.append(nodes)
    for g, sel in edge_groups(mesh, curve_geo).items():
        name = (edge_names or {}).get(g, f"Edge{g + 1}")
        gid = fm.addGroup(name, "Edge")
        fm.addGroupElements(gid, [int(e) for e in edge_ids[sel]])
        nodes = sorted({v + 1 for k in sel for v in edge_nodes[k]})
        gid = fm.addGroup(f"{name}_Nodes", "Node")
        fm.addGroupElements(gid, nodes)
    if point_nodes is not None:
        for g, p in zip(point_geo, point_nodes):
            gid = fm.addGroup(f"Point{g + 1}_Nodes", "Node")
            fm.addGroupElements(gid, [int(p) + 1])
    return fm
