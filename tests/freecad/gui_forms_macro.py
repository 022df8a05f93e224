# Run inside the real FreeCAD GUI (under xvfb-run) by test_fc_gui.py; not a pytest module.
# Loads both task panels' forms again and again, each shown as a task dialog and closed, and
# records every named child widget that load_form's namespace lacks or holds with another
# class than Qt's meta object gives (PySide could hand back a plain QWidget wrapper: 14 of
# 40 loads on FreeCAD 1.0 before load_form re-wrapped them).  Writes the findings as JSON to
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
    from PySide import QtCore, QtGui

    from anisomesh.freecad import resources
    from anisomesh.freecad.gui import taskpanel

    real = getattr(taskpanel, "_rewrapped", None)

    def counting(*args):
        result["rewrapped"] += 1
        return real(*args)

    if real is not None:
        taskpanel._rewrapped = counting

    class Shown:
        """A task dialog of one loaded form."""

        def __init__(self, ui_file):
            self.form, self.widgets = taskpanel.load_form(resources.ui(ui_file))

    for k in range(LOADS):
        panel = Shown(("taskpanel.ui", "adapt_panel.ui")[k % 2])
        for child in panel.form.findChildren(QtCore.QObject):
            name, cls = child.objectName(), child.metaObject().className()
            if name and cls in taskpanel._TYPED:
                held = getattr(panel.widgets, name, None)
                if held is None or type(held).__name__ != cls:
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
