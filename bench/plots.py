"""Pictures of one mesh: the triangulation coloured by minimum metric angle, and the histogram
of those angles (matplotlib, Agg backend; one PNG per case and mesher).

The histogram always covers every triangle.  Above ``MAX_DRAWN`` triangles a picture of the
whole mesh would be a solid blot (and slow), so the mesh panel then shows only the central
tenth of the bounding box, where the elements stay visible.
"""
from __future__ import annotations

import numpy as np

MAX_DRAWN = 200_000


def mesh_picture(path: str, points: np.ndarray, tri: np.ndarray, angles: np.ndarray,
                 title: str, min_angle: float = 20.0) -> None:
    """Write ``path``: left the mesh (triangles coloured by min metric angle), right the histogram."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    fig, (ax, hx) = plt.subplots(1, 2, figsize=(12, 5.4), gridspec_kw={"width_ratios": [1.25, 1]})
    P = points[tri]
    sel = np.arange(len(tri))
    note = ""
    if len(tri) > MAX_DRAWN:
        lo, hi = points.min(axis=0), points.max(axis=0)
        c, half = 0.5 * (lo + hi), 0.05 * (hi - lo)
        cen = P.mean(axis=1)
        sel = np.nonzero(np.all(np.abs(cen - c) <= half, axis=1))[0]
        note = " (central window)"
        ax.set_xlim(c[0] - half[0], c[0] + half[0])
        ax.set_ylim(c[1] - half[1], c[1] + half[1])
    pc = PolyCollection(P[sel], array=angles[sel], cmap="viridis", edgecolors="k",
                        linewidths=0.15 if len(sel) > 5000 else 0.4, clim=(0.0, 60.0))
    ax.add_collection(pc)
    if not note:
        ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_title(f"{title}: {len(tri)} triangles{note}", fontsize=10)
    fig.colorbar(pc, ax=ax, shrink=0.8, label="min metric angle (deg)")
    hx.hist(angles, bins=np.arange(0.0, 61.0, 1.0), color="#3b6ea5")
    hx.axvline(min_angle, color="r", lw=1)
    hx.set_yscale("log")
    hx.set_xlabel("minimum metric angle per triangle (deg, vertex metrics)")
    hx.set_ylabel("triangles")
    hx.set_title(f"min {angles.min():.1f} deg, p1 {np.percentile(angles, 1):.1f} deg, "
                 f"{100 * np.mean(angles < min_angle):.2f}% below {min_angle:g}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
