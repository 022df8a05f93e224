# Run inside the real FreeCAD GUI (under xvfb-run) by test_fc_gui_adapt.py; not a pytest module.
# Builds the plate analysis, checks when "Adapt mesh to result" is active, runs it from an
# analysis, adapts one step in its task panel (ellipses of the derived metric drawn before
# meshing, history table), cancels a second adaptation, and writes the findings as JSON to
# $ANISOMESH_GUI_RESULT.  Exits FreeCAD when done.
import gc
import os
import sys
import traceback

import FreeCAD
import FreeCADGui

sys.path.insert(0, os.environ["ANISOMESH_TEST_DIR"])
result = {"steps": []}
out = os.environ["ANISOMESH_GUI_RESULT"]
shot = os.environ["ANISOMESH_GUI_SHOT"]


def step(name, value=True):
    result["steps"].append(name)
    result[name] = value


def adapt_panel():
    from anisomesh.freecad.gui.adapt_panel import AdaptPanel
    return [p for p in gc.get_objects() if isinstance(p, AdaptPanel) and getattr(p, "form", None) is not None][-1]


def table(tp):
    t = tp.form.history
    return [[t.item(r, c).text() for c in range(t.columnCount())] for r in range(t.rowCount())]


try:
    FreeCADGui.activateWorkbench("AnisomeshWorkbench")
    step("command_registered", "Anisomesh_AdaptToResult" in FreeCADGui.listCommands())
    from fc_analyses import plate_analysis
    doc = FreeCAD.newDocument("AdaptGui")
    analysis, mesh = plate_analysis(doc, h1=20.0, h2=20.0, order=2)
    FreeCADGui.SendMsgToActiveView("ViewFit")
    cmd = FreeCADGui.Command.get("Anisomesh_AdaptToResult")
    FreeCADGui.Selection.clearSelection()
    FreeCADGui.updateGui()
    step("inactive_without_selection", not cmd.isActive())
    FreeCADGui.Selection.addSelection(mesh.Sketch)
    FreeCADGui.updateGui()
    step("inactive_on_sketch", not cmd.isActive())
    FreeCADGui.Selection.clearSelection()
    FreeCADGui.Selection.addSelection(analysis)
    FreeCADGui.updateGui()
    step("active_with_analysis", cmd.isActive())
    FreeCADGui.runCommand("Anisomesh_AdaptToResult")
    FreeCADGui.updateGui()
    step("panel_open", bool(FreeCADGui.Control.activeDialog()))
    tp = adapt_panel()
    tp.form.targetNodes.setValue(400)
    tp.form.iterations.setValue(1)
    tp.form.field.setEditText("vonMises")
    step("adapt_ok", tp.adapt())
    step("panel_error", tp.form.error.text())
    step("table", table(tp))
    step("ellipses_drawn", list(tp.ellipses_drawn))
    step("size_mode", mesh.SizeMode)
    step("mesh_nodes", int(mesh.FemMesh.NodeCount))
    step("history_nodes", [s.nodes for s in tp.history.steps])
    step("buttons_after", [tp.form.adaptButton.isEnabled(), tp.form.cancelButton.isEnabled()])
    mw = FreeCADGui.getMainWindow()
    mw.grab().save(shot)
    step("screenshot", os.path.exists(shot))
    # cancel a second adaptation as soon as it starts: the mesh stays, the panel says why
    from PySide import QtCore
    nodes_before = int(mesh.FemMesh.NodeCount)
    QtCore.QTimer.singleShot(0, tp.form.cancelButton.click)
    step("cancel_returned", tp.adapt())
    step("cancel_error", tp.form.error.text())
    step("nodes_after_cancel", int(mesh.FemMesh.NodeCount) == nodes_before)
    tp.reject()
    FreeCADGui.updateGui()
    step("panel_closed", not FreeCADGui.Control.activeDialog())
    results = [o for o in doc.Objects if o.isDerivedFrom("Fem::FemResultObject")]
    FreeCADGui.Selection.clearSelection()
    FreeCADGui.Selection.addSelection(results[0])
    FreeCADGui.updateGui()
    step("active_with_result", len(results) == 1 and cmd.isActive())
except Exception:  # report everything to the test
    result["error"] = traceback.format_exc()
finally:
    from fc_gui import write_and_exit
    write_and_exit(result, out)
