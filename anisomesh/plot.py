"""Pictures of meshes (PNG and any format matplotlib writes), for the CLI, docs and tests.

matplotlib is imported lazily and only its object-oriented Agg canvas is used (no pyplot, no
global backend switch), so plotting works headless and inside FreeCAD alike.
"""
from __future__ import annotations

import os
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike


def metric_angles(metric, points: ArrayLike) -> np.ndarray:
    """Direction (radians, in (-pi/2, pi/2]) of the largest size of ``metric`` at ``points``:
    the colouring used by ``plot_mesh(..., values=...)`` to show anisotropy."""
    from .metric.tensors import tensor_to_sizes
    return tensor_to_sizes(metric(np.asarray(points, dtype=float)))[2]


def plot_mesh(mesh, path: str | os.PathLike, title: Optional[str] = None,
              values: Optional[ArrayLike] = None, values_label: str = "",
              cyclic: Optional[bool] = None, dpi: int = 150, size: float = 8.0) -> None:
    """Draw ``mesh`` into the picture file ``path``.

    Triangles are drawn with thin edges; curve edges (``mesh.edges``) bold.  ``values``, one
    per triangle, colours the triangles (e.g. ``metric_angles(metric, centroids)``); angles
    are shown with a cyclic colour map (``cyclic=None`` guesses it from ``values_label``
    containing "angle").  ``size`` is the longer side of the figure in inches.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.tri import Triangulation

    pts = np.asarray(mesh.points, dtype=float)
    tri = np.asarray(mesh.triangles, dtype=np.int64)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    ext = np.maximum(hi - lo, 1e-300)
    aspect = ext[1] / ext[0]
    w, h = (size, max(2.0, size * aspect)) if aspect <= 1 else (max(2.0, size / aspect), size)
    fig = Figure(figsize=(w, h + (0.5 if title else 0.0)))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_aspect("equal")
    lw = float(np.clip(40.0 / np.sqrt(max(len(tri), 1)), 0.05, 0.6))
    if len(tri):
        T = Triangulation(pts[:, 0], pts[:, 1], tri)
        if values is not None:
            vals = np.asarray(values, dtype=float).reshape(-1)
            if len(vals) != len(tri):
                raise ValueError(f"values needs one entry per triangle ({len(tri)}), got {len(vals)}")
            is_cyclic = ("angle" in values_label.lower()) if cyclic is None else cyclic
            pc = ax.tripcolor(T, facecolors=vals, cmap="twilight" if is_cyclic else "viridis",
                              edgecolors="k", linewidth=lw * 0.5)
            fig.colorbar(pc, ax=ax, shrink=0.8, label=values_label)
        ax.triplot(T, color="0.25", linewidth=lw)
    if len(mesh.edges):
        segs = pts[np.asarray(mesh.edges, dtype=np.int64)]
        ax.add_collection(LineCollection(segs, colors="k", linewidths=max(1.0, 4 * lw)))
    pad = 0.02 * ext.max()
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_title(title or f"{len(pts)} points, {len(tri)} triangles")
    fig.tight_layout()
    fig.savefig(os.fspath(path), dpi=dpi)
