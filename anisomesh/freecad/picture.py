"""A PNG picture of a sketch mesh (matplotlib, Agg backend): triangles, curve edges, nodes."""
from __future__ import annotations

import numpy as np


def save_picture(result, path: str, title: str = "") -> None:
    """Draw ``result`` (a :class:`~anisomesh.freecad.api.SketchMesh`) in sketch coordinates.

    Triangles in grey, curve edges coloured per sketch geometry, second-order curve nodes as dots.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mesh = result.mesh
    P = np.asarray(mesh.points)
    fig, ax = plt.subplots(figsize=(9, 6), dpi=120)
    ax.triplot(P[:, 0], P[:, 1], mesh.triangles, color="0.45", lw=0.35)
    cmap = plt.get_cmap("tab10")
    for k, g in enumerate(sorted(set(result.curve_geo))):
        curves = [i for i, cg in enumerate(result.curve_geo) if cg == g]
        for i in curves:
            c = mesh.curves[i]
            t = np.linspace(c.t0, c.t1, 200)
            xy = c.point(t)
            ax.plot(xy[:, 0], xy[:, 1], color=cmap(k % 10), lw=1.4, label=f"Edge{g + 1}" if i == curves[0] else None)
    if result.settings.order == 2 and len(mesh.edges):
        tm = mesh.edge_params.mean(axis=1)
        mids = np.array([mesh.curves[c].point(t) for c, t in zip(mesh.edge_curve, tm)])
        ax.plot(mids[:, 0], mids[:, 1], ".", color="k", ms=2)
    ax.set_aspect("equal")
    ax.legend(loc="upper left", fontsize=7, ncol=2)
    ax.set_title(title or f"{mesh.n_triangles} triangles, {result.femmesh.NodeCount} nodes, "
                          f"min metric angle {result.min_metric_angle:.1f} deg")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
