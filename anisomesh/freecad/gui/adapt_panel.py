"""Task panel "Adapt mesh to result": field, target nodes, iterations, norm; Adapt/Cancel.

*Adapt* runs :func:`anisomesh.freecad.adapt_analysis` on the analysis in the GUI thread (it
builds FEM objects and runs FEM's CalculiX tools, which must happen in the thread that owns
the document); its progress callback updates the bar and lets Qt process events, so the panel
and the 3D view stay responsive while a mesh is computed and while CalculiX runs (ccx is a
separate process, polled every 50 ms: :func:`anisomesh.freecad.ccx.run_ccx`).  *Cancel
adaptation* stops the meshing at the engine's next report and kills a running ccx.  Each
metric is drawn as unit ellipses over the face before it is meshed (derived from the result and
intersected with the object's local sizes); the steps fill the history table.  A failed or
cancelled step keeps the last good mesh and result; the panel says why in red.  The dialog
does not close while an adaptation runs: Close/Escape ask it to cancel and close when it has
stopped.
"""
from __future__ import annotations

from typing import List, Optional

import FreeCADGui
from PySide import QtGui

from ...errors import AnisomeshError
from .. import resources
from ..adapt import AdaptError, AdaptHistory, AdaptStep, adapt_analysis, anisomesh_mesh_of
from ..regions import object_settings
from ..result_field import DISPLACEMENT_COMPONENTS
from ..result_mode import sizing_from
from ..sketch import read_sketch
from .overlay import MetricOverlay
from .taskpanel import load_form

#: fields offered in the combo box (it is editable: any field or expression works)
FIELDS = ["vonMises", "PrincipalMax", "PrincipalMin", "MaxShear", "DisplacementLengths"] + list(DISPLACEMENT_COMPONENTS)
#: history table columns: (title, AdaptStep attribute, format)
COLUMNS = (("Step", "step", "{}"), ("Nodes", "nodes", "{}"), ("Triangles", "triangles", "{}"),
           ("Peak", "peak", "{:.6g}"), ("Change", "change", "{:+.2%}"), ("Seconds", "seconds", "{:.2f}"))


class AdaptPanel:
    """Adapts the anisomesh mesh of ``analysis``; ``form`` is ``resources/ui/adapt_panel.ui``, ``widgets``
    its widgets (:func:`~anisomesh.freecad.gui.taskpanel.load_form`)."""

    def __init__(self, analysis):
        self.analysis = analysis
        self.mesh = anisomesh_mesh_of(analysis)
        self.form, self.widgets = load_form(resources.ui("adapt_panel.ui"))
        self.form.setWindowIcon(QtGui.QIcon(resources.icon("adapt_to_result.svg")))
        f = self.widgets
        f.field.addItems(FIELDS)
        sizing = sizing_from(self.mesh)
        f.field.setEditText(sizing.field)
        f.targetNodes.setValue(int(sizing.target_nodes))
        f.iterations.setValue(3)
        f.norm.setValue(float(sizing.norm))
        f.target.setText(f"Analysis {analysis.Label}, mesh {self.mesh.Label}: {self.mesh.Status}")
        f.history.setColumnCount(len(COLUMNS))
        f.history.setHorizontalHeaderLabels([c[0] for c in COLUMNS])
        f.adaptButton.clicked.connect(self.adapt)
        f.cancelButton.clicked.connect(self.cancel)
        self.overlay = MetricOverlay()
        self.running = False
        self.cancel_asked = False
        self.close_when_done = False
        self.history: Optional[AdaptHistory] = None
        self.ellipses_drawn: List[int] = []      # ellipses drawn per derived metric

    # --- progress and metric hooks of adapt_analysis ----------------------------------------
    def _progress(self, fraction: float, message: str) -> bool:
        self.widgets.progress.setValue(int(1000 * max(0.0, min(1.0, fraction))))
        self.widgets.progress.setFormat(f"{message} %p%")
        QtGui.QApplication.processEvents()
        return not self.cancel_asked

    def _show_metric(self, step: int, metric) -> None:
        """Draw the metric step ``step`` meshes with over the face, before it is meshed: the one
        derived from the result, intersected with the object's local sizes."""
        self.overlay.remove()
        if not self.widgets.showEllipses.isChecked():
            return
        try:
            sg = read_sketch(self.mesh.Sketch)
            combined = object_settings(self.mesh).metric(sg, base=metric)
            drawn = self.overlay.show(combined, sg, self.mesh.Shape.Shape)
        except (AnisomeshError, ValueError, RuntimeError) as exc:   # drawing is not worth a failed step
            self.widgets.error.setText(f"cannot draw the metric of step {step}: {exc}")
            return
        self.ellipses_drawn.append(drawn)
        FreeCADGui.updateGui()

    # --- actions ------------------------------------------------------------------------------
    def adapt(self) -> bool:
        """Run the adaptation with the panel's settings; True when every step succeeded."""
        if self.running:
            return False
        f = self.widgets
        f.error.setText("")
        self.cancel_asked = False
        self.set_running(True)
        ok = False
        try:
            self.history = adapt_analysis(self.analysis, f.field.currentText(), f.targetNodes.value(),
                                          f.iterations.value(), norm=f.norm.value(), mesh=self.mesh,
                                          progress=self._progress, on_metric=self._show_metric)
            ok = True
        except AdaptError as exc:
            self.history = exc.history
            f.error.setText(str(exc))
        except (AnisomeshError, ValueError) as exc:
            f.error.setText(f"Cannot adapt: {exc}")
        finally:
            self.set_running(False)
        self.show_history()
        f.progress.setValue(1000 if ok else 0)
        f.target.setText(f"Analysis {self.analysis.Label}, mesh {self.mesh.Label}: {self.mesh.Status}")
        if self.mesh.ViewObject is not None:
            self.mesh.ViewObject.Visibility = True
        FreeCADGui.updateGui()
        if self.close_when_done:
            self.close()
        return ok

    def cancel(self) -> None:
        """Stop the running phase: meshing at the engine's next report, CalculiX at once (ccx
        is killed); the last good mesh and result stay."""
        if self.running:
            self.cancel_asked = True

    def set_running(self, running: bool) -> None:
        self.running = running
        self.widgets.adaptButton.setEnabled(not running)
        self.widgets.cancelButton.setEnabled(running)

    def show_history(self) -> None:
        """Fill the table with the steps of the last adaptation."""
        steps: List[AdaptStep] = self.history.steps if self.history else []
        table = self.widgets.history
        table.setRowCount(len(steps))
        for row, s in enumerate(steps):
            for col, (_, attr, fmt) in enumerate(COLUMNS):
                value = getattr(s, attr)
                table.setItem(row, col, QtGui.QTableWidgetItem("" if value is None else fmt.format(value)))
        table.resizeColumnsToContents()

    # --- task dialog protocol ---------------------------------------------------------------
    def getStandardButtons(self) -> int:
        return int(QtGui.QDialogButtonBox.Close)

    def reject(self) -> bool:
        """Close/Escape: close; while adapting, cancel and close once the step has stopped."""
        if self.running:
            self.cancel_asked = True
            self.close_when_done = True
            return False
        self.close()
        return True

    def close(self) -> None:
        self.overlay.remove()
        FreeCADGui.Control.closeDialog()
