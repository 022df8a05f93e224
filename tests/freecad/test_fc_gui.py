"""The real FreeCAD GUI under Xvfb: workbench, command on a sketch, task panel, mesh, screenshot."""
from __future__ import annotations

import json
import os
import shutil
import subprocess

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))


@pytest.mark.gui
def test_workbench_command_and_mesh_in_gui(out_dir, user_home, tmp_path):
    if shutil.which("xvfb-run") is None or shutil.which("freecad") is None:
        pytest.skip("the FreeCAD GUI test needs xvfb-run and the freecad GUI binary")
    result = tmp_path / "gui.json"
    shot = os.path.join(out_dir, "gui_screenshot.png")
    for old in (shot, shot.replace(".png", "_3dview.png")):
        if os.path.exists(old):
            os.remove(old)
    env = dict(os.environ, FREECAD_USER_HOME=user_home, ANISOMESH_GUI_RESULT=str(result),
               ANISOMESH_GUI_SHOT=shot, QTWEBENGINE_CHROMIUM_FLAGS="--no-sandbox")
    proc = subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 1400x900x24", "freecad",
                           os.path.join(HERE, "gui_macro.py")],
                          env=env, capture_output=True, text=True, encoding="utf-8", errors="replace",
                          timeout=240)
    assert result.exists(), f"the macro wrote no result\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    r = json.loads(result.read_text(encoding="utf-8"))
    assert "error" not in r, r.get("error")
    assert r["workbench"] == "AnisomeshWorkbench"
    assert r["command_registered"] and r["inactive_without_selection"] and r["active_with_sketch"]
    assert r["mesh_object_created"] and r["task_panel_open"] and r["ellipses_drawn"]
    assert r["mesh_ok"], r.get("panel_error")
    assert r["node_count"] > 50 and r["femmesh_nodes"] == r["node_count"]
    assert r["panel_results"].startswith("OK")
    assert r["selected_bl_geometry"] == "4"
    assert not r["cancel_returned_ok"] and "cancel" in r["cancel_error"].lower()
    assert r["nodes_after_cancel"] == r["node_count"]
    assert r["screenshot"] and os.path.getsize(shot) > 10000
    assert r["view_image"] and os.path.getsize(shot.replace(".png", "_3dview.png")) > 3000
    assert r["panel_closed"]
