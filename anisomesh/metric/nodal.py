"""A metric given by tensors at the nodes of a triangle mesh, interpolated anywhere.

Inside the mesh the tensor at a point is the log-Euclidean barycentric interpolation of its
triangle's three corner tensors, ``exp(sum_i l_i log M_i)``: it stays SPD, its eigenvalues
stay between those of the corners, and sizes vary geometrically (as metrics do) rather than
linearly.  Outside the mesh (between a curved boundary and the mesh's chords, say) the
tensor of the nearest node is used.  Point location: :class:`anisomesh.metric.locate.MeshLocator`.
"""
from __future__ import annotations

from typing import Any, Dict

import numpy as np
from numpy.typing import ArrayLike

from ..errors import MetricError
from .check import check_metric
from .fields import Metric
from .locate import MeshLocator
from .tensors import eig_bounds, join, log_tensor, split, spectral_abc

#: ``to_dict`` format tag and version
KIND, VERSION = "NodalMetric", 1


class NodalMetric(Metric):
    """Metric from SPD ``tensors`` (N, 2, 2) at ``points`` (N, 2) of the mesh ``triangles``.

    ``triangles`` are corner triangles (T, 3); a (T, 6) tria6 array is accepted and its
    corners kept (mid-side nodes keep their tensors, which the nearest-node rule outside the
    mesh may use).  Tensors are symmetrised on input (the off-diagonal averaged), so
    :meth:`to_dict` / :meth:`from_dict` round-trip bit for bit.
    """

    def __init__(self, points: ArrayLike, triangles: ArrayLike, tensors: ArrayLike, label: str = ""):
        pts = np.ascontiguousarray(points, dtype=float)
        tri = np.asarray(triangles)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise MetricError(f"NodalMetric: points must have shape (N, 2), got {pts.shape}")
        if tri.ndim != 2 or tri.shape[1] not in (3, 6) or not len(tri) or not np.issubdtype(tri.dtype, np.integer):
            raise MetricError(f"NodalMetric: triangles must be integer (T, 3) or (T, 6) with T >= 1, "
                              f"got {tri.dtype} {tri.shape}")
        tri = np.ascontiguousarray(tri[:, :3], dtype=np.int64)
        if tri.min() < 0 or tri.max() >= len(pts):
            raise MetricError(f"NodalMetric: triangles refer to nodes outside 0..{len(pts) - 1}")
        M = np.asarray(tensors, dtype=float)
        if M.shape != (len(pts), 2, 2):
            raise MetricError(f"NodalMetric: tensors must have shape ({len(pts)}, 2, 2), got {M.shape}")
        self.points, self.triangles = pts, tri
        self.tensors = check_metric(join(*split(M)), pts)
        self.label = label
        self._log = split(log_tensor(self.tensors))
        self._locator = MeshLocator(pts, tri)
        lam_min, lam_max = eig_bounds(self.tensors)
        self.h_min = float(1.0 / np.sqrt(lam_max.max()))
        self.h_max = float(1.0 / np.sqrt(lam_min.min()))

    def _eval(self, pts: np.ndarray) -> np.ndarray:
        tri, bary = self._locator.locate(pts)
        inside = tri >= 0
        out = np.empty((len(pts), 2, 2))
        if inside.any():
            corners = self.triangles[tri[inside]]
            w = bary[inside]
            a, b, c = ((comp[corners] * w).sum(axis=1) for comp in self._log)
            out[inside] = join(*spectral_abc(a, b, c, np.exp))
        if not inside.all():
            out[~inside] = self.tensors[self._locator.nearest_node(pts[~inside])]
        return out

    def describe(self) -> str:
        what = f" ({self.label})" if self.label else ""
        return (f"nodal metric{what} on {len(self.points)} nodes, {len(self.triangles)} triangles, "
                f"sizes {self.h_min:.4g}..{self.h_max:.4g}")

    def to_dict(self) -> Dict[str, Any]:
        """JSON-friendly plain lists: ``points`` [[x, y]], ``triangles`` [[i, j, k]],
        ``tensors`` [[a, b, c]] (the components of ``[[a, b], [b, c]]``), plus a tag."""
        a, b, c = split(self.tensors)
        return {"kind": KIND, "version": VERSION, "label": self.label,
                "points": self.points.tolist(), "triangles": self.triangles.tolist(),
                "tensors": np.stack([a, b, c], axis=1).tolist()}

    @classmethod
    def from_dict(cls, d: Dict[str, Any]) -> "NodalMetric":
        """The metric :meth:`to_dict` wrote (the same arrays bit for bit, so it evaluates
        identically)."""
        if not isinstance(d, dict) or d.get("kind") != KIND:
            raise MetricError(f"NodalMetric.from_dict: not a {KIND} dict (kind={d.get('kind') if isinstance(d, dict) else None!r})")
        if d.get("version") != VERSION:
            raise MetricError(f"NodalMetric.from_dict: unsupported version {d.get('version')!r} (expected {VERSION})")
        abc = np.asarray(d["tensors"], dtype=float).reshape(-1, 3)
        tri = np.asarray(d["triangles"], dtype=np.int64).reshape(-1, 3)
        pts = np.asarray(d["points"], dtype=float).reshape(-1, 2)
        return cls(pts, tri, join(abc[:, 0], abc[:, 1], abc[:, 2]), label=str(d.get("label", "")))
