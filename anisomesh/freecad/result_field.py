"""A FEM result as nodal values on its 2-D mesh, in sketch coordinates.

A ``Fem::FemResultObject`` (CalculiX through ``femtools.ccxtools``, FreeCAD 0.20 and 1.x)
holds per-node lists (``vonMises``, ``PrincipalMax``, ``DisplacementLengths``,
``NodeStressXX``, ...) in the order of its ``NodeNumbers``, and links in ``Mesh`` the result
mesh it was computed on (a copy of the analysis mesh read back from the solver's output, in
global coordinates).  :func:`read_result_field` maps that mesh's nodes into the sketch plane
(the inverse of the sketch's global placement), takes its triangles (tria3 or tria6: corners,
then the mid-side nodes of edges n0n1, n1n2, n2n0, SMESH's order; on FreeCAD 1.x, whose
result meshes hold CalculiX's wedges through the shell thickness, the mid-surface of the
wedges) and evaluates the field.

The field is an expression (:mod:`anisomesh.expr`) of the result's per-node lists by their
property names, plus ``DisplacementX``/``DisplacementY``/``DisplacementZ`` (the global
components of ``DisplacementVectors``): ``"vonMises"``, ``"abs(PrincipalMax)"``,
``"vonMises / 100 + DisplacementLengths"``.  Several fields separated by ``;`` give one column
each (their metrics are intersected by :func:`anisomesh.metric.from_field`).  Because the
result's own mesh is used, a result stays readable after the analysis mesh was remeshed.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Sequence

import numpy as np

from ..errors import AnisomeshError
from ..expr import compile_expression

#: the field used when none is named
DEFAULT_FIELD = "vonMises"
#: derived displacement components: name -> index into DisplacementVectors
DISPLACEMENT_COMPONENTS = {"DisplacementX": 0, "DisplacementY": 1, "DisplacementZ": 2}


class ResultFieldError(AnisomeshError, ValueError):
    """A FEM result cannot be read as a field (names the result object and why)."""


@dataclass
class ResultField:
    """Nodal values of a result on its mesh, in sketch coordinates.

    ``points`` (N, 2) sketch coordinates (mm); ``triangles`` (T, 3) or (T, 6) indices into
    ``points``; ``values`` (N, k), one column per field of ``fields``; ``node_ids`` (N, 2) the
    result's node numbers whose mean each point is (the same number twice where the result
    mesh is 2-D; see :func:`_surface_triangles` for FreeCAD 1.x's wedges).
    """

    points: np.ndarray
    triangles: np.ndarray
    values: np.ndarray
    fields: List[str]
    node_ids: np.ndarray

    def peak(self) -> float:
        """The largest value of the first field (its units: MPa for stresses, mm for
        displacements)."""
        return float(np.max(self.values[:, 0]))


def split_fields(field: str) -> List[str]:
    """The ``;``-separated field expressions of ``field``, stripped (ResultFieldError if none)."""
    parts = [p.strip() for p in str(field).split(";") if p.strip()]
    if not parts:
        raise ResultFieldError(f"no field named in {field!r} (e.g. {DEFAULT_FIELD!r})")
    return parts


def nodal_lists(result) -> Dict[str, np.ndarray]:
    """Every per-node float list of ``result`` by property name, plus the displacement
    components; each (N,) in the order of ``result.NodeNumbers``."""
    n = len(result.NodeNumbers)
    out: Dict[str, np.ndarray] = {}
    for name in result.PropertiesList:
        if name == "NodeNumbers" or result.getTypeIdOfProperty(name) != "App::PropertyFloatList":
            continue
        values = getattr(result, name)
        if len(values) == n:
            out[name] = np.asarray(values, dtype=float)
    vectors = list(getattr(result, "DisplacementVectors", []) or [])
    if len(vectors) == n and n:
        xyz = np.array([[v.x, v.y, v.z] for v in vectors], dtype=float)
        for name, axis in DISPLACEMENT_COMPONENTS.items():
            out[name] = xyz[:, axis]
    return out


def _evaluate(result, fields: Sequence[str]) -> np.ndarray:
    """(N, k) values of the field expressions over the result's nodal lists."""
    lists = nodal_lists(result)
    if not lists:
        raise ResultFieldError(f"result {result.Label!r} holds no nodal values "
                               f"(NodeNumbers has {len(result.NodeNumbers)} entries)")
    names = sorted(lists)
    columns = []
    for text in fields:
        try:
            expr = compile_expression(text, names)
        except AnisomeshError as exc:
            raise ResultFieldError(f"result {result.Label!r}: field {text!r}: {exc} (nodal values: "
                                   f"{', '.join(names)})") from None
        values = expr(*[lists[k] for k in names])
        bad = ~np.isfinite(values)
        if bad.any():
            node = int(result.NodeNumbers[int(np.flatnonzero(bad)[0])])
            raise ResultFieldError(f"result {result.Label!r}: field {text!r} is not finite at "
                                   f"node {node} ({int(bad.sum())} nodes in all)")
        if np.ptp(values) == 0.0:
            raise ResultFieldError(f"result {result.Label!r}: field {text!r} is constant "
                                   f"({values[0]:g}): nothing to adapt to")
        columns.append(values)
    return np.stack(columns, axis=1)


#: node positions, in SMESH's order, of the mid-surface of the wedges CalculiX expands shells and
#: plane elements into: per triangle node, the wedge nodes averaged into it (one node or two)
_WEDGE_SURFACE = {
    15: ((12, 12), (13, 13), (14, 14), (6, 9), (7, 10), (8, 11)),   # penta15 -> tria6
    6: ((0, 3), (1, 4), (2, 5)),                                     # penta6 -> tria3
}


def _surface_triangles(femmesh, label: str) -> np.ndarray:
    """(T, 3 or 6, 2) node numbers of the triangles of ``femmesh``: per triangle node the two
    result nodes whose mean it is (the same node twice when the result mesh is 2-D).

    FreeCAD 0.20 has CalculiX write shell results on the 2-D mesh (``*NODE FILE, OUTPUT=2d``):
    the faces are the triangles.  FreeCAD 1.x asks for ``OUTPUT=3d``, and the result mesh is
    CalculiX's expansion of each triangle into a wedge through the thickness (15 nodes for
    tria6, 6 for tria3): the mid-surface corners are the wedge's mid-height nodes (tria6) or
    the means of its bottom and top corners (tria3), its mid-side nodes the means of the
    bottom and top mid-edge nodes.
    """
    if femmesh.VolumeCount:
        vols = [femmesh.getElementNodes(v) for v in femmesh.Volumes]
        sizes = sorted({len(v) for v in vols})
        if len(sizes) != 1 or sizes[0] not in _WEDGE_SURFACE:
            raise ResultFieldError(f"result mesh of {label!r} holds {len(vols)} volume elements of "
                                   f"{sizes} nodes: only 2-D (shell or plane) results can be read, "
                                   f"as faces or as CalculiX's wedges through the thickness")
        pick = np.asarray(_WEDGE_SURFACE[sizes[0]])
        return np.asarray(vols, dtype=np.int64)[:, pick]
    faces = [femmesh.getElementNodes(f) for f in femmesh.Faces]
    if not faces:
        raise ResultFieldError(f"result mesh of {label!r} holds no faces")
    sizes = sorted({len(f) for f in faces})
    if sizes not in ([3], [6]):
        raise ResultFieldError(f"result mesh of {label!r}: faces must all be tria3 or all tria6, "
                               f"found faces of {sizes} nodes")
    faces = np.asarray(faces, dtype=np.int64)
    return np.stack([faces, faces], axis=2)


def counter_clockwise(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """``triangles`` (tria3 or tria6) with those clockwise in ``points`` turned around (a
    wedge's bottom face can face either way once mapped into the sketch plane)."""
    a, b, c = (points[triangles[:, i]] for i in range(3))
    cw = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]) < 0
    order = [0, 2, 1, 5, 4, 3] if triangles.shape[1] == 6 else [0, 2, 1]
    out = triangles.copy()
    out[cw] = triangles[cw][:, order]
    return out


def to_sketch_plane(xyz: np.ndarray, placement, label: str) -> np.ndarray:
    """(N, 2) sketch coordinates of (N, 3) global points through the inverse of ``placement``;
    ResultFieldError when a point lies off the sketch plane (beyond 1e-4 of the extent)."""
    m = placement.inverse().toMatrix()
    a = np.array([[m.A11, m.A12, m.A13, m.A14], [m.A21, m.A22, m.A23, m.A24],
                  [m.A31, m.A32, m.A33, m.A34]])
    local = xyz @ a[:, :3].T + a[:, 3]
    extent = float(np.ptp(local[:, :2], axis=0).max()) if len(local) else 0.0
    off = np.abs(local[:, 2])
    if len(off) and off.max() > 1e-4 * extent:
        raise ResultFieldError(f"result mesh of {label!r} does not lie in the sketch's plane "
                               f"(a node is {off.max():.6g} mm off it)")
    return local[:, :2]


def read_result_field(result, placement, field: str = DEFAULT_FIELD) -> ResultField:
    """The field ``field`` of the FEM result ``result`` on its mesh, in the sketch plane of
    ``placement`` (the sketch's global placement).  Raises :class:`ResultFieldError` naming
    the result and what is wrong (no mesh, 3-D elements, a bad expression, nodes without
    values, a constant field)."""
    label = getattr(result, "Label", str(result))
    if not result.isDerivedFrom("Fem::FemResultObject"):
        raise ResultFieldError(f"{label!r} is a {result.TypeId}, not a Fem::FemResultObject")
    mesh_obj = getattr(result, "Mesh", None)
    if mesh_obj is None or not hasattr(mesh_obj, "FemMesh"):
        raise ResultFieldError(f"result {label!r} links no result mesh (its Mesh property is empty)")
    fields = split_fields(field)
    values = _evaluate(result, fields)
    ids = np.asarray(result.NodeNumbers, dtype=np.int64)
    femmesh = mesh_obj.FemMesh
    pairs = _surface_triangles(femmesh, label)
    index = np.full(int(max(ids.max(), pairs.max())) + 1, -1, dtype=np.int64)
    index[ids] = np.arange(len(ids))
    rows = index[pairs]
    if (rows < 0).any():
        missing = int(pairs[rows < 0][0])
        raise ResultFieldError(f"result {label!r} has no values at node {missing} of its mesh "
                               f"({mesh_obj.Label!r})")
    nodes = femmesh.Nodes
    try:
        xyz = np.array([[nodes[i].x, nodes[i].y, nodes[i].z] for i in ids.tolist()], dtype=float)
    except KeyError as exc:
        raise ResultFieldError(f"result {label!r} names node {exc.args[0]}, which its mesh "
                               f"({mesh_obj.Label!r}) does not hold") from None
    # one point per distinct pair (nodes no triangle uses, e.g. of free edges, drop out)
    keys, inverse = np.unique(np.sort(rows.reshape(-1, 2), axis=1), axis=0, return_inverse=True)
    triangles = inverse.reshape(rows.shape[:2])
    points = to_sketch_plane(0.5 * (xyz[keys[:, 0]] + xyz[keys[:, 1]]), placement, label)
    return ResultField(points, counter_clockwise(points, triangles),
                       0.5 * (values[keys[:, 0]] + values[keys[:, 1]]),
                       fields, ids[keys])

