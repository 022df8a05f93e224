# Run inside the real FreeCAD GUI (under xvfb-run) by test_fc_gui.py; not a pytest module.
# Loads the Anisomesh workbench, makes a sketch, runs "Anisotropic mesh from sketch" on it,
# presses Mesh in the task panel, cancels a mesh, tries to close the dialog under a running
# mesh, saves a screenshot and writes the findings as JSON to $ANISOMESH_GUI_RESULT.  Exits
# FreeCAD when done.
import os
import sys
import time
import traceback

import FreeCAD
import FreeCADGui

sys.path.insert(0, os.environ["ANISOMESH_TEST_DIR"])
from fc_gui import active_when_selected  # noqa: E402  (found through ANISOMESH_TEST_DIR)

result = {"steps": []}
out = os.environ["ANISOMESH_GUI_RESULT"]
shot = os.environ["ANISOMESH_GUI_SHOT"]
mesh_too = os.environ.get("ANISOMESH_GUI_MESH", "1") == "1"


def step(name, value=True):
    result["steps"].append(name)
    result[name] = value


def run_events(tp, seconds=120.0, check=None):
    """Let the GUI run (processEvents) until the panel's mesh has ended; a 10 ms timer shows
    how promptly the GUI thread handled events meanwhile.  ``check()`` runs on every turn.
    Returns (seconds the mesh ran, timer ticks, longest gap between ticks in seconds)."""
    from PySide import QtCore, QtGui
    ticks = []
    timer = QtCore.QTimer()
    timer.setInterval(10)
    timer.timeout.connect(lambda: ticks.append(time.perf_counter()))
    timer.start()
    start = time.perf_counter()
    while tp.meshing and time.perf_counter() - start < seconds:
        QtGui.QApplication.processEvents()
        if check is not None:
            check()
        time.sleep(0.002)
    ran = time.perf_counter() - start
    timer.stop()
    gaps = [b - a for a, b in zip([start] + ticks, ticks + [time.perf_counter()])]
    return ran, len(ticks), max(gaps)


def task_panel():
    """The open dialog's TaskPanel (FreeCAD drops a closed dialog's ``form``)."""
    from anisomesh.freecad.gui.taskpanel import TaskPanel
    return [p for p in __import__("gc").get_objects()
            if isinstance(p, TaskPanel) and getattr(p, "form", None) is not None][-1]


try:
    sys.path.insert(0, os.path.dirname(out))
    FreeCADGui.activateWorkbench("AnisomeshWorkbench")
    step("workbench", FreeCADGui.activeWorkbench().name())
    import anisomesh
    from anisomesh.freecad import resources
    step("anisomesh_file", anisomesh.__file__)
    step("icons_found", all(os.path.isfile(resources.icon(n))
                            for n in ("anisomesh.svg", "mesh_from_sketch.svg", "mesh_object.svg")))
    step("form_found", os.path.isfile(resources.ui("taskpanel.ui")))
    step("workbench_icon", FreeCADGui.getWorkbench("AnisomeshWorkbench").Icon)
    step("command_registered", "Anisomesh_MeshFromSketch" in FreeCADGui.listCommands())
    import Part
    import Sketcher  # noqa: F401
    V = FreeCAD.Vector
    doc = FreeCAD.newDocument("GuiTest")
    sk = doc.addObject("Sketcher::SketchObject", "Sketch")
    pts = [V(0, 0, 0), V(60, 0, 0), V(60, 30, 0), V(0, 30, 0)]
    for i in range(4):
        sk.addGeometry(Part.LineSegment(pts[i], pts[(i + 1) % 4]), False)
    sk.addGeometry(Part.Circle(V(30, 15, 0), V(0, 0, 1), 6), False)
    doc.recompute()
    FreeCADGui.SendMsgToActiveView("ViewFit")
    cmd = FreeCADGui.Command.get("Anisomesh_MeshFromSketch")
    step("inactive_without_selection", not active_when_selected(cmd))
    step("active_with_sketch", active_when_selected(cmd, sk))
    FreeCADGui.runCommand("Anisomesh_MeshFromSketch")
    FreeCADGui.updateGui()
    meshes = [o for o in doc.Objects if type(getattr(o, "Proxy", None)).__name__ == "AnisoMesh"]
    step("mesh_object_created", len(meshes) == 1)
    obj = meshes[0]
    step("display_modes", [obj.ViewObject.DisplayMode] + list(obj.ViewObject.listDisplayModes()))
    panel = FreeCADGui.Control.activeDialog()
    step("task_panel_open", bool(panel))
    tp = task_panel()
    tp.widgets.h1.setValue(4.0)
    tp.widgets.h2.setValue(1.5)
    tp.widgets.angle.setValue(30.0)
    tp.widgets.showEllipses.setChecked(True)
    FreeCADGui.updateGui()
    step("ellipses_drawn", tp.overlay.node is not None and not tp.widgets.error.text())
    settings_before = tp.settings()
    # boundary-layer edges picked from the 3D view (the sketch's circle is its Edge5)
    FreeCADGui.Selection.clearSelection()
    FreeCADGui.Selection.addSelection(sk, "Edge5")
    tp.use_selected_edges()
    step("selected_bl_geometry", tp.widgets.blGeometry.text())
    tp.widgets.blGeometry.setText("")
    FreeCADGui.Selection.clearSelection()
    # local sizes: curvature, a mesh region on the bottom edge (geometry 0), a layer thickness
    tp.widgets.curvaturePerTurn.setValue(16)
    tp.widgets.regionGeometry.setText("0")
    tp.widgets.regionSize.setValue(1.0)
    tp.widgets.blThickness.setValue(2.5)
    s = tp.settings()
    step("panel_local_sizes", [s.curvature_per_turn, s.region_geometry, s.region_size, s.bl_thickness])
    if mesh_too:
        step("mesh_started", tp.mesh())
        step("mesh_events", run_events(tp))
        step("mesh_ok", obj.Status.startswith("OK"))
        step("panel_error", tp.widgets.error.text())
        step("panel_results", tp.widgets.results.text())
        step("node_count", int(obj.NodeCount))
        step("femmesh_nodes", int(obj.FemMesh.NodeCount))
        step("object_local_sizes", [int(obj.CurvatureElementsPerTurn), list(obj.RegionGeometry),
                                    float(obj.RegionSize.Value)])
        # Cancel during a finer meshing: the previous mesh stays, the panel says why
        from PySide import QtCore
        tp.widgets.h1.setValue(0.6)
        tp.widgets.h2.setValue(0.3)
        QtCore.QTimer.singleShot(0, tp.widgets.cancelButton.click)
        tp.mesh()
        run_events(tp)
        step("cancel_status", obj.Status)
        step("cancel_error", tp.widgets.error.text())
        step("nodes_after_cancel", int(obj.FemMesh.NodeCount))
        tp.load(settings_before)
    FreeCADGui.updateGui()
    # the window grab leaves the OpenGL view blank under Xvfb: render the 3D view offscreen
    # and paint it into the MDI area of the grabbed window
    from PySide import QtGui
    view = FreeCADGui.ActiveDocument.ActiveView
    view.viewTop()
    view.fitAll()
    mw = FreeCADGui.getMainWindow()
    mdi = mw.findChild(QtGui.QMdiArea)
    rect = mdi.viewport().geometry()
    rect.moveTopLeft(mdi.viewport().mapTo(mw, rect.topLeft() - rect.topLeft()))
    view_png = shot.replace(".png", "_3dview.png")
    view.saveImage(view_png, rect.width(), rect.height(), "White")
    step("view_image", os.path.exists(view_png))
    pix = mw.grab()
    painter = QtGui.QPainter(pix)
    painter.drawImage(rect, QtGui.QImage(view_png))
    painter.end()
    pix.save(shot)
    step("screenshot", os.path.exists(shot))
    tp.accept()          # the settings differ from the object's: meshes, closes when done
    run_events(tp)
    FreeCADGui.updateGui()
    step("panel_closed", not FreeCADGui.Control.activeDialog())
    # "Mesh region" on the mesh object: a FEM MeshRegion in its MeshRegionList, FEM's own panel
    region_cmd = FreeCADGui.Command.get("Anisomesh_MeshRegion")
    step("region_command_active", active_when_selected(region_cmd, obj))
    FreeCADGui.runCommand("Anisomesh_MeshRegion")
    FreeCADGui.updateGui()
    region = obj.MeshRegionList[-1] if obj.MeshRegionList else None
    step("region_made", [region.Proxy.Type, float(region.CharacteristicLength.Value)] if region else None)
    step("region_panel_open", bool(FreeCADGui.Control.activeDialog()))
    FreeCADGui.ActiveDocument.resetEdit()
    FreeCADGui.updateGui()
    step("region_under_mesh", [o.Name for o in obj.ViewObject.claimChildren()] == [region.Name])
    if mesh_too:
        region.References = [(sk, "Edge3")]               # the top edge (y = 30)
        region.CharacteristicLength = 0.75
        obj.touch()
        doc.recompute()
        P = [v for v in obj.FemMesh.Nodes.values() if abs(v.y - 30.0) < 1e-9]
        step("region_nodes_on_top", [obj.Status.startswith("OK"), len(P)])
    if mesh_too:
        # Close the dialog while a mesh runs: Close (the dialog's button box) and Escape
        # (reject) must not close it under the running mesh; Escape cancels the mesh, and the
        # dialog closes once the worker has stopped, keeping the previous mesh.
        from PySide import QtCore, QtGui
        FreeCADGui.ActiveDocument.setEdit(obj.Name)
        FreeCADGui.updateGui()
        tp = task_panel()
        nodes_before = int(obj.FemMesh.NodeCount)
        tp.widgets.h1.setValue(0.5)
        tp.widgets.h2.setValue(0.25)
        seen = {"closed_while_running": False}

        def try_to_close():
            box = tp.buttons
            seen["box"] = box is not None
            seen["buttons_disabled"] = box is not None and not any(b.isEnabled() for b in box.buttons())
            for b in (box.buttons() if box is not None else []):
                b.click()
            seen["open_after_click"] = bool(FreeCADGui.Control.activeDialog())
            seen["worker_alive_at_reject"] = tp.job is not None and tp.job.running
            seen["reject_returned"] = tp.reject()
            seen["open_after_reject"] = bool(FreeCADGui.Control.activeDialog())
            seen["job"] = tp.job

        def watch():
            job = seen.get("job")
            if job is not None and job.running and not FreeCADGui.Control.activeDialog():
                seen["closed_while_running"] = True

        QtCore.QTimer.singleShot(300, try_to_close)
        tp.mesh()
        ran, ticks, gap = run_events(tp, check=watch)
        for _ in range(20):
            QtGui.QApplication.processEvents()
        job = seen.pop("job", None)
        step("close_attempt", dict(seen, ran=ran, ticks=ticks, max_gap=gap,
                                   worker_ended=job is not None and not job.running,
                                   open_after_mesh=bool(FreeCADGui.Control.activeDialog()),
                                   status=obj.Status,
                                   nodes_kept=int(obj.FemMesh.NodeCount) == nodes_before))
except Exception:  # report everything to the test
    result["error"] = traceback.format_exc()
finally:
    sys.path.insert(0, os.environ["ANISOMESH_TEST_DIR"])
    from fc_gui import write_and_exit
    write_and_exit(result, out)
