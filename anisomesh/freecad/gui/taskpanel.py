"""Task panel of the anisomesh mesh object: metric, boundary layer, quality, Mesh/Cancel.

Meshing runs in the GUI thread; the engine's progress callback moves the progress bar, keeps
the GUI responsive (``processEvents``) and returns False once Cancel was pressed, which makes
:func:`anisomesh.generate` stop (``Cancelled``).  Errors appear in the panel (red) and, through
:func:`anisomesh.freecad.feature.run`, in the report view.
"""
from __future__ import annotations

import FreeCADGui
from PySide import QtCore, QtGui

from ...errors import AnisomeshError
from .. import resources
from ..feature import run
from ..settings import SIZE_MODES, MeshSettings, apply_settings, settings_from
from .overlay import MetricOverlay


class TaskPanel:
    """Edits one mesh object; ``form`` is loaded from ``resources/ui/taskpanel.ui``."""

    def __init__(self, obj):
        self.obj = obj
        self.form = FreeCADGui.PySideUic.loadUi(resources.ui("taskpanel.ui"))
        self.form.setWindowIcon(QtGui.QIcon(resources.icon("mesh_from_sketch.svg")))
        f = self.form
        f.sizeMode.addItems(list(SIZE_MODES))
        f.order.addItems(["1st (tria3)", "2nd (tria6, nodes on curves)"])
        self.overlay = MetricOverlay()
        self.cancel_requested = False
        self.meshing = False
        self.load(settings_from(obj))
        self.show_results()
        f.meshButton.clicked.connect(self.mesh)
        f.cancelButton.clicked.connect(self.cancel)
        f.sizeMode.currentIndexChanged.connect(self.update_enabled)
        f.showEllipses.toggled.connect(self.update_overlay)
        f.blUseSelected.clicked.connect(self.use_selected_edges)
        for w in (f.h1, f.h2, f.angle, f.blNormal, f.blGrowth, f.blTangent):
            w.valueChanged.connect(self.update_overlay)
        for w in (f.h1Expr, f.h2Expr, f.angleExpr, f.blGeometry):
            w.editingFinished.connect(self.update_overlay)
        self.update_enabled()

    # --- settings <-> widgets -------------------------------------------------------------
    def load(self, s: MeshSettings) -> None:
        f = self.form
        f.sizeMode.setCurrentIndex(SIZE_MODES.index(s.size_mode))
        f.h1.setValue(s.h1)
        f.h2.setValue(s.h2)
        f.angle.setValue(s.angle)
        f.h1Expr.setText(s.h1_expr)
        f.h2Expr.setText(s.h2_expr)
        f.angleExpr.setText(s.angle_expr)
        f.blGeometry.setText(", ".join(str(g) for g in s.bl_geometry))
        f.blNormal.setValue(s.bl_normal)
        f.blGrowth.setValue(s.bl_growth)
        f.blTangent.setValue(s.bl_tangent)
        f.minAngle.setValue(s.min_angle)
        f.gradation.setValue(s.gradation)
        f.maxSites.setValue(int(s.max_sites))
        f.order.setCurrentIndex(int(s.order) - 1)

    def settings(self) -> MeshSettings:
        """The settings shown in the panel (ValueError for an unreadable geometry list)."""
        f = self.form
        text = f.blGeometry.text().replace(";", ",")
        try:
            bl = [int(t) for t in text.split(",") if t.strip()]
        except ValueError:
            raise ValueError(f"boundary layer geometry must be integers separated by commas, got {text!r}")
        return MeshSettings(size_mode=SIZE_MODES[f.sizeMode.currentIndex()], h1=f.h1.value(),
                            h2=f.h2.value(), angle=f.angle.value(), h1_expr=f.h1Expr.text(),
                            h2_expr=f.h2Expr.text(), angle_expr=f.angleExpr.text(), bl_geometry=bl,
                            bl_normal=f.blNormal.value(), bl_growth=f.blGrowth.value(),
                            bl_tangent=f.blTangent.value(), min_angle=f.minAngle.value(),
                            gradation=f.gradation.value(), max_sites=f.maxSites.value(),
                            order=f.order.currentIndex() + 1)

    def update_enabled(self, *_):
        const = self.form.sizeMode.currentIndex() == 0
        for w in ("h1", "h2", "angle"):
            getattr(self.form, w).setEnabled(const)
        for w in ("h1Expr", "h2Expr", "angleExpr"):
            getattr(self.form, w).setEnabled(not const)
        self.update_overlay()

    def show_error(self, message: str) -> None:
        self.form.error.setText(message)

    def show_results(self) -> None:
        o = self.obj
        self.form.results.setText(
            f"{o.Status}\nNodes {o.NodeCount}, triangles {o.TriangleCount}, min metric angle "
            f"{o.MinMetricAngle:.1f}°, time {o.MeshingTime:.2f} s")

    # --- actions ----------------------------------------------------------------------------
    def use_selected_edges(self) -> None:
        """Boundary-layer geometry from the edges selected in the 3D view (sketch or face)."""
        from ..sketch import geometry_near, read_sketch
        try:
            sg = read_sketch(self.obj.Sketch)
            geos = []
            for sel in FreeCADGui.Selection.getSelectionEx():
                for sub in sel.SubObjects:
                    if sub.ShapeType == "Edge":
                        mid = sub.valueAt(0.5 * (sub.FirstParameter + sub.LastParameter))
                        geos.append(geometry_near(sg, (mid.x, mid.y, mid.z)))
        except AnisomeshError as exc:
            self.show_error(str(exc))
            return
        if not geos:
            self.show_error("select edges of the sketch or of its face in the 3D view first")
            return
        self.form.blGeometry.setText(", ".join(str(g) for g in sorted(set(geos))))
        self.show_error("")
        self.update_overlay()

    def update_overlay(self, *_):
        """Redraw the metric ellipses (when shown) for the settings in the panel."""
        self.overlay.remove()
        if not self.form.showEllipses.isChecked() or self.meshing:
            return
        from ..sketch import read_sketch
        try:
            sg = read_sketch(self.obj.Sketch)
            metric = self.settings().metric(sg)
            self.obj.Shape.recompute()
            n = self.overlay.show(metric, sg, self.obj.Shape.Shape)
        except (AnisomeshError, ValueError) as exc:
            self.show_error(f"cannot draw the metric: {exc}")
            return
        self.show_error("" if n else "no grid point inside the sketch's face")

    def progress(self, fraction: float, message: str) -> bool:
        self.form.progress.setValue(int(1000 * max(0.0, min(1.0, fraction))))
        self.form.progress.setFormat(f"{message} %p%")
        QtGui.QApplication.processEvents(QtCore.QEventLoop.AllEvents, 50)
        return not self.cancel_requested

    def cancel(self) -> None:
        self.cancel_requested = True

    def mesh(self) -> bool:
        """Store the panel's settings in the object and mesh; True on success."""
        if self.meshing:
            return False
        f = self.form
        self.show_error("")
        try:
            apply_settings(self.obj, self.settings())
        except (AnisomeshError, ValueError) as exc:
            self.show_error(str(exc))
            return False
        self.cancel_requested, self.meshing = False, True
        f.meshButton.setEnabled(False)
        f.cancelButton.setEnabled(True)
        f.progress.setValue(0)
        ok = False
        try:
            self.obj.Shape.recompute()
            run(self.obj, progress=self.progress)
            self.obj.purgeTouched()
            self.obj.Shape.purgeTouched()
            self.obj.ViewObject.Visibility = True
            ok = True
        except (AnisomeshError, ValueError) as exc:
            self.show_error(f"Meshing failed: {exc}")
        finally:
            self.meshing = False
            f.meshButton.setEnabled(True)
            f.cancelButton.setEnabled(False)
            f.progress.setValue(1000 if ok else 0)
        self.show_results()
        FreeCADGui.updateGui()
        return ok

    # --- task dialog protocol ---------------------------------------------------------------
    def getStandardButtons(self) -> int:
        return int(QtGui.QDialogButtonBox.Ok | QtGui.QDialogButtonBox.Cancel)

    def accept(self) -> bool:
        """OK: mesh with the panel's settings unless the current mesh already has them."""
        try:
            unchanged = self.settings() == settings_from(self.obj) and self.obj.NodeCount > 0
        except (AnisomeshError, ValueError) as exc:
            self.show_error(str(exc))
            return False
        if not unchanged and not self.mesh():
            return False
        self.close()
        return True

    def reject(self) -> bool:
        self.cancel_requested = True
        self.close()
        return True

    def close(self) -> None:
        self.overlay.remove()
        FreeCADGui.ActiveDocument.resetEdit()
