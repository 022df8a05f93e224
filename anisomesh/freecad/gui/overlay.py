"""Draw metric unit ellipses over a sketch in the 3D view (coin3d), before meshing."""
from __future__ import annotations

import numpy as np

import FreeCAD
import FreeCADGui
from pivy import coin

from ..ellipses import grid_centers, unit_ellipses


class MetricOverlay:
    """Unit ellipses of a metric at grid points inside the sketch's face, in global coordinates."""

    def __init__(self):
        self.node = None
        self.view = None

    def show(self, metric, sg, face_shape, count: int = 14) -> int:
        """Replace the drawn ellipses; returns how many were drawn."""
        self.remove()

        def inside(xy):
            p = FreeCAD.Vector(*sg.to_global(np.asarray(xy).reshape(1, 2))[0])
            return face_shape.isInside(p, 1e-9, False)

        centers = grid_centers(sg, inside, count)
        if not len(centers):
            return 0
        polys = unit_ellipses(metric, centers)
        # lift the curves a little off the sketch plane so the shaded mesh does not hide them
        span = float(np.ptp(centers, axis=0).max()) if len(centers) > 1 else 1.0
        normal = sg.placement.Rotation.multVec(FreeCAD.Vector(0, 0, 1))
        xyz = sg.to_global(polys.reshape(-1, 2)) + 1e-3 * span * np.array([normal.x, normal.y, normal.z])
        sep = coin.SoSeparator()
        color = coin.SoBaseColor()
        color.rgb = (0.85, 0.15, 0.1)
        style = coin.SoDrawStyle()
        style.lineWidth = 2
        coords = coin.SoCoordinate3()
        coords.point.setValues(0, len(xyz), [tuple(map(float, p)) for p in xyz])
        lines = coin.SoLineSet()
        lines.numVertices.setValues(0, len(polys), [polys.shape[1]] * len(polys))
        for n in (color, style, coords, lines):
            sep.addChild(n)
        self.view = FreeCADGui.ActiveDocument.ActiveView
        self.view.getSceneGraph().addChild(sep)
        self.node = sep
        return len(polys)

    def remove(self) -> None:
        if self.node is not None and self.view is not None:
            try:
                self.view.getSceneGraph().removeChild(self.node)
            except (RuntimeError, AttributeError):  # the view was closed meanwhile
                pass
        self.node = self.view = None
