"""Task panel of the anisomesh mesh object: metric, boundary layer, quality, Mesh/Cancel.

*Mesh* reads the sketch (its Part geometry is copied) in the GUI thread and computes the mesh
in a worker thread (:class:`~anisomesh.freecad.background.BackgroundMesh`), so the GUI stays
responsive; a timer polls the worker for progress and, when it has ended, builds the FEM mesh
and writes it and the results into the object, in the GUI thread that owns the document.
*Cancel meshing* makes the engine's progress callback return False (``Cancelled``).  While a
mesh runs the dialog cannot close under it: its OK/Close buttons are disabled, OK does nothing,
and Close/Escape cancel the mesh and close the dialog once the worker has stopped.  Errors
appear in the panel (red) and, through :func:`anisomesh.freecad.feature.record_failure`, in the
report view.
"""
from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace
from typing import Callable, List, Optional, Tuple

import FreeCADGui
from PySide import QtCore, QtGui

from ...errors import AnisomeshError
from .. import resources
from ..api import finish_mesh
from ..background import BackgroundMesh
from ..feature import record_failure, record_result, sketch_of
from ..regions import fem_regions, object_settings
from ..result_mode import metric_of
from ..settings import SIZE_MODES, MeshSettings, apply_settings, settings_from
from ..sketch import read_sketch
from .overlay import MetricOverlay

#: how often (ms) the GUI thread looks at the worker's progress
POLL_MS = 50


def geometry_list(text: str, what: str) -> list:
    """Sketch geometry indices typed as ``"4, 5"`` (``;`` works too); ValueError naming
    ``what`` for anything else."""
    text = text.replace(";", ",")
    try:
        return [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise ValueError(f"{what} geometry must be integers separated by commas, got {text!r}") from None


#: widget classes of the panels' .ui files whose named children the panels use (Qt class names)
_TYPED = ("QDoubleSpinBox", "QSpinBox", "QComboBox", "QLineEdit", "QCheckBox", "QPushButton",
          "QLabel", "QGroupBox", "QProgressBar", "QPlainTextEdit", "QTextEdit", "QTableWidget")


def load_form(path: str) -> Tuple[object, SimpleNamespace]:
    """The form of the .ui file ``path`` and a namespace holding a typed reference to each of
    its named child widgets (``widgets.h1`` a ``QDoubleSpinBox``).

    A child's Python wrapper can come back as a plain ``QWidget`` (no ``value()`` or
    ``text()``), from ``form.name``, ``findChild`` and ``findChildren`` alike: measured under
    Xvfb, 14 children in 40 forms of this panel loaded and closed in turn on FreeCAD 1.0
    (PySide2), about 1 in 40 on 1.1 (PySide6); most likely shiboken's wrapper map, keyed by
    address, still held the wrapper of a widget of an earlier, deleted form at the same
    address.  Such a wrapper must not be used at all (on 1.1, ``objectName()`` on one crashed
    FreeCAD).  So the names and classes are read from the .ui file itself and each child is
    found by both (``findChild``, a search on the live form); where PySide leaves it out, the
    wrapper it has (found as a ``QObject``, and not called) is taken out of shiboken's map
    (``invalidate``), so that the second search makes a new one of the right class.  The panels
    read their widgets from the namespace only.
    """
    form = FreeCADGui.PySideUic.loadUi(path)
    widgets = SimpleNamespace()
    for name, class_name in _named_widgets(path):
        cls = getattr(QtGui, class_name, None)
        if cls is None:
            continue
        child = form.findChild(cls, name)
        if child is None:      # PySide leaves out a child whose wrapper is of another class
            stale = form.findChild(QtCore.QObject, name)
            if stale is not None:
                _shiboken().invalidate(stale)
                child = form.findChild(cls, name)
        if child is None or not isinstance(child, cls):
            raise RuntimeError(f"{path}: the form has no {class_name} named {name!r}")
        setattr(widgets, name, child)
    return form, widgets


def _named_widgets(path: str) -> List[Tuple[str, str]]:
    """``(name, class)`` of the widgets of the .ui file ``path`` whose class is in ``_TYPED``."""
    import xml.etree.ElementTree as ET
    return [(w.get("name"), w.get("class")) for w in ET.parse(path).iter("widget")
            if w.get("name") and w.get("class") in _TYPED]


def _shiboken():
    """shiboken6 (PySide6, FreeCAD 1.1) or shiboken2 (PySide2)."""
    try:
        import shiboken6 as shiboken
    except ImportError:
        import shiboken2 as shiboken
    return shiboken


class TaskPanel:
    """Edits one mesh object; ``form`` is loaded from ``resources/ui/taskpanel.ui`` and
    ``widgets`` holds its widgets (:func:`load_form`; not named ``ui``, which FreeCAD's task
    dialog reads as the path of a .ui file)."""

    def __init__(self, obj):
        self.obj = obj
        self.form, self.widgets = load_form(resources.ui("taskpanel.ui"))
        self.form.setWindowIcon(QtGui.QIcon(resources.icon("mesh_from_sketch.svg")))
        f = self.widgets
        f.sizeMode.addItems(list(SIZE_MODES))
        f.order.addItems(["1st (tria3)", "2nd (tria6, nodes on curves)"])
        self.overlay = MetricOverlay()
        self.job: Optional[BackgroundMesh] = None
        self.when_done: Optional[Callable[[bool], None]] = None
        self.buttons = None                    # the dialog's OK/Close box, see modifyStandardButtons
        self.timer = QtCore.QTimer(self.form)
        self.timer.setInterval(POLL_MS)
        self.timer.timeout.connect(self.poll)
        self.form.destroyed.connect(self._abandon)
        self.load(settings_from(obj))
        self.show_results()
        f.meshButton.clicked.connect(self.mesh)
        f.cancelButton.clicked.connect(self.cancel)
        f.sizeMode.currentIndexChanged.connect(self.update_enabled)
        f.showEllipses.toggled.connect(self.update_overlay)
        f.blUseSelected.clicked.connect(self.use_selected_edges)
        for w in (f.h1, f.h2, f.angle, f.blNormal, f.blGrowth, f.blTangent, f.blThickness,
                  f.curvaturePerTurn, f.regionSize):
            w.valueChanged.connect(self.update_overlay)
        for w in (f.h1Expr, f.h2Expr, f.angleExpr, f.blGeometry, f.regionGeometry):
            w.editingFinished.connect(self.update_overlay)
        self.update_enabled()

    # --- settings <-> widgets -------------------------------------------------------------
    def load(self, s: MeshSettings) -> None:
        f = self.widgets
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
        f.blThickness.setValue(s.bl_thickness)
        f.curvaturePerTurn.setValue(int(s.curvature_per_turn))
        f.regionGeometry.setText(", ".join(str(g) for g in s.region_geometry))
        f.regionSize.setValue(s.region_size)
        f.minAngle.setValue(s.min_angle)
        f.gradation.setValue(s.gradation)
        f.maxSites.setValue(int(s.max_sites))
        f.order.setCurrentIndex(int(s.order) - 1)

    def settings(self) -> MeshSettings:
        """The settings shown in the panel (ValueError for an unreadable geometry list)."""
        f = self.widgets
        bl = geometry_list(f.blGeometry.text(), "boundary layer")
        region = geometry_list(f.regionGeometry.text(), "mesh region")
        return MeshSettings(curvature_per_turn=f.curvaturePerTurn.value(), region_geometry=region,
                            region_size=f.regionSize.value(), bl_thickness=f.blThickness.value(),
                            size_mode=SIZE_MODES[f.sizeMode.currentIndex()], h1=f.h1.value(),
                            h2=f.h2.value(), angle=f.angle.value(), h1_expr=f.h1Expr.text(),
                            h2_expr=f.h2Expr.text(), angle_expr=f.angleExpr.text(), bl_geometry=bl,
                            bl_normal=f.blNormal.value(), bl_growth=f.blGrowth.value(),
                            bl_tangent=f.blTangent.value(), min_angle=f.minAngle.value(),
                            gradation=f.gradation.value(), max_sites=f.maxSites.value(),
                            order=f.order.currentIndex() + 1)

    def update_enabled(self, *_):
        const = self.widgets.sizeMode.currentIndex() == 0
        for w in ("h1", "h2", "angle"):
            getattr(self.widgets, w).setEnabled(const)
        for w in ("h1Expr", "h2Expr", "angleExpr"):
            getattr(self.widgets, w).setEnabled(not const)
        self.update_overlay()

    def show_error(self, message: str) -> None:
        self.widgets.error.setText(message)

    def show_results(self) -> None:
        o = self.obj
        self.widgets.results.setText(
            f"{o.Status}\nNodes {o.NodeCount}, triangles {o.TriangleCount}, min metric angle "
            f"{o.MinMetricAngle:.1f}°, time {o.MeshingTime:.2f} s")

    # --- actions ----------------------------------------------------------------------------
    def use_selected_edges(self) -> None:
        """Boundary-layer geometry from the edges selected in the 3D view (sketch or face)."""
        from ..sketch import geometry_near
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
        self.widgets.blGeometry.setText(", ".join(str(g) for g in sorted(set(geos))))
        self.show_error("")
        self.update_overlay()

    @property
    def meshing(self) -> bool:
        """True while a worker computes a mesh (until :meth:`poll` has taken its outcome)."""
        return self.job is not None

    def update_overlay(self, *_):
        """Redraw the metric ellipses (when shown) for the settings in the panel."""
        self.overlay.remove()
        if not self.widgets.showEllipses.isChecked() or self.meshing:
            return
        try:
            sg = read_sketch(self.obj.Sketch)
            s = replace(self.settings(), regions=fem_regions(self.obj))
            stored = metric_of(self.obj) if s.size_mode == self.obj.SizeMode == "Result" else None
            metric = s.metric(sg, base=stored)
            self.obj.Shape.recompute()
            n = self.overlay.show(metric, sg, self.obj.Shape.Shape)
        except (AnisomeshError, ValueError) as exc:
            self.show_error(f"cannot draw the metric: {exc}")
            return
        self.show_error("" if n else "no grid point inside the sketch's face")

    def cancel(self) -> None:
        """Cancel meshing: the worker stops at the engine's next progress report."""
        if self.job is not None:
            self.job.cancel()

    def mesh(self) -> bool:
        """Store the panel's settings in the object and start meshing in a worker thread;
        True when it started (:meth:`poll` finishes it)."""
        if self.meshing:
            return False
        self.show_error("")
        try:
            apply_settings(self.obj, self.settings())
        except (AnisomeshError, ValueError) as exc:
            self.show_error(str(exc))
            return False
        try:
            self.obj.Shape.recompute()
            sg = read_sketch(sketch_of(self.obj))
            metric = metric_of(self.obj)       # size mode Result: the stored metric as the base
            settings = object_settings(self.obj)   # with the FEM mesh regions
        except (AnisomeshError, ValueError) as exc:
            record_failure(self.obj, exc)
            self.show_error(f"Meshing failed: {exc}")
            self.show_results()
            return False
        self.job = BackgroundMesh(sg, settings, metric)
        self.job.start()
        self.set_running(True)
        return True

    def set_running(self, running: bool) -> None:
        """Buttons and polling for a running (or ended) mesh."""
        f = self.widgets
        f.meshButton.setEnabled(not running)
        f.cancelButton.setEnabled(running)
        if self.buttons is not None:
            for button in self.buttons.buttons():
                button.setEnabled(not running)
        if running:
            f.progress.setValue(0)
            self.timer.start()
        else:
            self.timer.stop()

    def poll(self) -> None:
        """Show the worker's progress; once it has ended, store its outcome in the object."""
        job = self.job
        if job is None:
            return
        self.widgets.progress.setValue(int(1000 * max(0.0, min(1.0, job.fraction))))
        self.widgets.progress.setFormat(f"{job.message} %p%")
        if job.running:
            return
        self.job = None
        ok = False
        try:
            result = finish_mesh(sketch_of(self.obj), job.sketch_geometry, job.settings, job.outcome())
        except (AnisomeshError, ValueError) as exc:
            record_failure(self.obj, exc)
            self.show_error(f"Meshing failed: {exc}")
        else:
            record_result(self.obj, result)
            self.obj.purgeTouched()
            self.obj.Shape.purgeTouched()
            self.obj.ViewObject.Visibility = True
            ok = True
        self.set_running(False)
        self.widgets.progress.setValue(1000 if ok else 0)
        self.show_results()
        FreeCADGui.updateGui()
        when_done, self.when_done = self.when_done, None
        if when_done is not None:
            when_done(ok)

    def _abandon(self, *_) -> None:
        """The form was deleted under a running mesh (e.g. its document closed): stop the worker."""
        if self.job is not None:
            self.job.cancel()

    # --- task dialog protocol ---------------------------------------------------------------
    def getStandardButtons(self) -> int:
        return int(QtGui.QDialogButtonBox.Ok | QtGui.QDialogButtonBox.Cancel)

    def modifyStandardButtons(self, box) -> None:
        """FreeCAD hands over the dialog's button box: kept to disable OK/Close while meshing."""
        self.buttons = box

    def accept(self) -> bool:
        """OK: close, after meshing with the panel's settings unless the current mesh already
        has them (the dialog then closes when that mesh succeeds); nothing while meshing."""
        if self.meshing:
            return False
        try:
            unchanged = self.settings() == settings_from(self.obj) and self.obj.NodeCount > 0
        except (AnisomeshError, ValueError) as exc:
            self.show_error(str(exc))
            return False
        if unchanged:
            self.close()
            return True
        if self.mesh():
            self.when_done = lambda ok: ok and self.close()
        return False

    def reject(self) -> bool:
        """Close/Escape: close; while meshing, cancel it and close once the worker has stopped."""
        if not self.meshing:
            self.close()
            return True
        self.job.cancel()
        self.when_done = lambda ok: self.close()
        return False

    def close(self) -> None:
        self.overlay.remove()
        FreeCADGui.ActiveDocument.resetEdit()
