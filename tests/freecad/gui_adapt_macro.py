# Run inside the real FreeCAD GUI (under xvfb-run) by test_fc_gui_adapt.py; not a pytest module.
# Builds the plate analysis, checks when "Adapt mesh to result" is active, runs it from an
# analysis, adapts one step in its task panel (ellipses of the derived metric drawn before
# meshing, history table), cancels a second adaptation while CalculiX runs, and writes the findings as JSON to
# $ANISOMESH_GUI_RESULT.  Exits FreeCAD when done.
import gc
import os
import sys
import traceback

import FreeCAD
import FreeCADGui

sys.path.insert(0, os.environ["ANISOMESH_TEST_DIR"])
from fc_gui import active_when_selected  # noqa: E402  (found through ANISOMESH_TEST_DIR)
result = {"steps": []}
out = os.environ["ANISOMESH_GUI_RESULT"]
shot = os.environ["ANISOMESH_GUI_SHOT"]


def step(name, value=True):
    result["steps"].append(name)
    result[name] = value


def adapt_panel():
    from anisomesh.freecad.gui.adapt_panel import AdaptPanel
    return [p for p in gc.get_objects() if isinstance(p, AdaptPanel) and getattr(p, "form", None) is not None][-1]


def ccx_children():
    """Process ids of the ccx processes this FreeCAD started (read from /proc)."""
    found = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{pid}/stat") as fh:
                stat = fh.read()
        except OSError:
            continue
        name, rest = stat[stat.index("(") + 1:stat.rindex(")")], stat[stat.rindex(")") + 2:].split()
        if name == "ccx" and int(rest[1]) == os.getpid() and rest[0] != "Z":
            found.append(int(pid))
    return found


def table(tp):
    t = tp.widgets.history
    return [[t.item(r, c).text() for c in range(t.columnCount())] for r in range(t.rowCount())]


try:
    FreeCADGui.activateWorkbench("AnisomeshWorkbench")
    step("command_registered", "Anisomesh_AdaptToResult" in FreeCADGui.listCommands())
    from fc_analyses import plate_analysis
    doc = FreeCAD.newDocument("AdaptGui")
    # curvature sizes off: in Result mode they would be intersected too (tested headless in
    # test_fc_adapt.py with a mesh region), and their evaluation costs this test 12 s
    analysis, mesh = plate_analysis(doc, h1=20.0, h2=20.0, order=2, curvature_per_turn=0)
    FreeCADGui.SendMsgToActiveView("ViewFit")
    cmd = FreeCADGui.Command.get("Anisomesh_AdaptToResult")
    step("inactive_without_selection", not active_when_selected(cmd))
    step("inactive_on_sketch", not active_when_selected(cmd, mesh.Sketch))
    step("active_with_analysis", active_when_selected(cmd, analysis))
    FreeCADGui.runCommand("Anisomesh_AdaptToResult")
    FreeCADGui.updateGui()
    step("panel_open", bool(FreeCADGui.Control.activeDialog()))
    tp = adapt_panel()
    tp.widgets.targetNodes.setValue(400)
    tp.widgets.iterations.setValue(1)
    tp.widgets.field.setEditText("vonMises")
    step("adapt_ok", tp.adapt())
    step("panel_error", tp.widgets.error.text())
    step("table", table(tp))
    step("ellipses_drawn", list(tp.ellipses_drawn))
    step("size_mode", mesh.SizeMode)
    step("mesh_nodes", int(mesh.FemMesh.NodeCount))
    step("history_nodes", [s.nodes for s in tp.history.steps])
    step("buttons_after", [tp.widgets.adaptButton.isEnabled(), tp.widgets.cancelButton.isEnabled()])
    mw = FreeCADGui.getMainWindow()
    mw.grab().save(shot)
    step("screenshot", os.path.exists(shot))
    # cancel a second adaptation while CalculiX runs: a timer of the event loop sees the solve
    # in the progress bar (so the loop runs during it) and clicks Cancel; ccx is killed, the
    # mesh and the last result stay, the panel says why
    from PySide import QtCore
    nodes_before = int(mesh.FemMesh.NodeCount)
    results_before = [o.Name for o in doc.Objects if o.isDerivedFrom("Fem::FemResultObject")]
    seen_solving = []

    def watch():
        if "CalculiX running" in tp.widgets.progress.format() and not seen_solving:
            seen_solving.append(ccx_children())
            tp.widgets.cancelButton.click()
            watcher.stop()

    watcher = QtCore.QTimer()
    watcher.setInterval(0)
    watcher.timeout.connect(watch)
    watcher.start()
    step("cancel_returned", tp.adapt())
    watcher.stop()
    step("ccx_seen_while_solving", seen_solving)
    step("ccx_left_after_cancel", ccx_children())
    step("cancel_error", tp.widgets.error.text())
    step("nodes_after_cancel", int(mesh.FemMesh.NodeCount) == nodes_before)
    step("results_after_cancel",
         [o.Name for o in doc.Objects if o.isDerivedFrom("Fem::FemResultObject")] == results_before)
    tp.reject()
    FreeCADGui.updateGui()
    step("panel_closed", not FreeCADGui.Control.activeDialog())
    results = [o for o in doc.Objects if o.isDerivedFrom("Fem::FemResultObject")]
    step("active_with_result", len(results) == 1 and active_when_selected(cmd, results[0]))
except Exception:  # report everything to the test
    result["error"] = traceback.format_exc()
finally:
    from fc_gui import write_and_exit
    write_and_exit(result, out)
