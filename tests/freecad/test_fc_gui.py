"""The real FreeCAD GUI under Xvfb: workbench, command on a sketch, task panel, mesh, screenshot."""
from __future__ import annotations

import os

import pytest

from fc_gui import run_gui_macro


@pytest.mark.gui
def test_workbench_command_and_mesh_in_gui(out_dir, user_home, tmp_path):
    result = tmp_path / "gui.json"
    shot = os.path.join(out_dir, "gui_screenshot.png")
    for old in (shot, shot.replace(".png", "_3dview.png")):
        if os.path.exists(old):
            os.remove(old)
    r = run_gui_macro("gui_macro.py", user_home, str(result), shot, timeout=240)
    assert r["workbench"] == "AnisomeshWorkbench"
    assert r["command_registered"] and r["inactive_without_selection"] and r["active_with_sketch"]
    assert r["mesh_object_created"] and r["task_panel_open"] and r["ellipses_drawn"]
    assert r["mesh_started"] and r["mesh_ok"], r.get("panel_error")
    assert r["node_count"] > 50 and r["femmesh_nodes"] == r["node_count"]
    assert r["panel_results"].startswith("OK")
    assert r["selected_bl_geometry"] == "4"
    assert r["panel_local_sizes"] == [16, [0], 1.0, 2.5]           # curvature, region, thickness
    assert r["object_local_sizes"] == [16, [0], 1.0]               # written into the object
    assert "cancel" in r["cancel_error"].lower() and r["cancel_status"].startswith("Failed")
    assert r["nodes_after_cancel"] == r["node_count"]
    assert r["screenshot"] and os.path.getsize(shot) > 10000
    assert r["view_image"] and os.path.getsize(shot.replace(".png", "_3dview.png")) > 3000
    assert r["panel_closed"]
    # "Mesh region": FEM's region object under the mesh object, FEM's panel, its size applied
    assert r["region_command_active"] and r["region_made"] == ["Fem::MeshRegion", 0.75]
    assert r["region_panel_open"] and r["region_under_mesh"]
    ok, top_nodes = r["region_nodes_on_top"]
    assert ok and top_nodes >= 60 / (0.75 * 2) * 2              # tria6: corners and mid-side nodes
    # closing the dialog under a running mesh: refused until the worker has stopped
    c = r["close_attempt"]
    assert c["worker_alive_at_reject"], c            # the attempt came while the mesh ran
    assert c["box"] and c["buttons_disabled"], c     # OK/Close disabled while meshing
    assert c["open_after_click"] and c["reject_returned"] is False and c["open_after_reject"], c
    assert not c["closed_while_running"], c
    assert c["worker_ended"] and not c["open_after_mesh"], c    # closed once the worker stopped
    assert "cancel" in c["status"].lower() and c["nodes_kept"], c
    # the GUI thread handled events all along: a 10 ms timer was never held up for long (the
    # worker shares the GIL with it, so on a loaded machine it ticks less often than 100/s,
    # but a responsive GUI answers well within half a second)
    assert c["ticks"] >= c["ran"] / 0.25 and c["max_gap"] < 0.5, c


@pytest.mark.gui
def test_panel_forms_give_typed_widgets_load_after_load(user_home, tmp_path):
    """40 loads of the two panels' forms, each shown and closed: load_form's namespace holds
    every named widget of the .ui file with its class (a plain QWidget wrapper is replaced), and the typed
    widgets work."""
    r = run_gui_macro("gui_forms_macro.py", user_home, str(tmp_path / "forms.json"), "", timeout=240)
    assert r["loads"] == 40 and r["wrong"] == [], r["wrong"][:5]
    assert r["values"] == [[1.25, "x + y"]] * 20
