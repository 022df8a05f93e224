# Run inside the real FreeCAD GUI (under xvfb-run) by test_fc_gui.py; not a pytest module.
# Loads both task panels' forms again and again, each shown as a task dialog and closed, and
# records every named widget of the .ui file that load_form's namespace lacks or holds with
# another class (PySide could hand back a plain QWidget wrapper: 14 children in 40 loads on
# FreeCAD 1.0 before load_form replaced such wrappers).  Writes the findings as JSON to
# $ANISOMESH_GUI_RESULT and exits FreeCAD.
import gc
import os
import sys
import traceback

import FreeCADGui

sys.path.insert(0, os.environ["ANISOMESH_TEST_DIR"])
from fc_gui import write_and_exit  # noqa: E402  (found through ANISOMESH_TEST_DIR)

LOADS = 40
result = {"loads": 0, "wrong": [], "rewrapped": 0}
out = os.environ["ANISOMESH_GUI_RESULT"]

try:
    from PySide import QtGui

    from anisomesh.freecad import resources
    from anisomesh.freecad.gui import taskpanel

    real = taskpanel._shiboken

    def counting():
        result["rewrapped"] += 1
        return real()

    taskpanel._shiboken = counting

    class Shown:
        """A task dialog of one loaded form."""

        def __init__(self, ui_file):
            self.form, self.widgets = taskpanel.load_form(resources.ui(ui_file))

    ui_files = ("taskpanel.ui", "adapt_panel.ui")
    for k in range(LOADS):
        panel = Shown(ui_files[k % 2])
        for name, cls in taskpanel._named_widgets(resources.ui(ui_files[k % 2])):
            held = getattr(panel.widgets, name, None)
            if held is None or type(held).__name__ != cls or held.objectName() != name:
                result["wrong"].append([k, name, cls, type(held).__name__])
        w = panel.widgets
        if hasattr(w, "h1Expr"):                      # the typed widgets work
            w.h1.setValue(1.25)
            w.h1Expr.setText("x + y")
            result.setdefault("values", []).append([w.h1.value(), w.h1Expr.text()])
        FreeCADGui.Control.showDialog(panel)
        for _ in range(5):
            QtGui.QApplication.processEvents()
        FreeCADGui.Control.closeDialog()
        for _ in range(5):
            QtGui.QApplication.processEvents()
        del panel, w
        gc.collect()
        result["loads"] += 1
except Exception:
    result["error"] = traceback.format_exc()
write_and_exit(result, out)
