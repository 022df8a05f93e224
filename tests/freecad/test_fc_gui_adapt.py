"""The real FreeCAD GUI under Xvfb: "Adapt mesh to result" on an analysis, with CalculiX."""
from __future__ import annotations

import os

import pytest

from fc_gui import run_gui_macro


@pytest.mark.gui
def test_adapt_command_and_panel_in_gui(out_dir, user_home, tmp_path, ccx_binary):
    shot = os.path.join(out_dir, "gui_adapt_screenshot.png")
    if os.path.exists(shot):
        os.remove(shot)
    r = run_gui_macro("gui_adapt_macro.py", user_home, str(tmp_path / "gui_adapt.json"), shot, timeout=300)
    assert r["command_registered"] and r["inactive_without_selection"] and r["inactive_on_sketch"]
    assert r["active_with_analysis"] and r["panel_open"]
    assert r["adapt_ok"] and not r["panel_error"], r["panel_error"]
    # the history table: steps 0 and 1, the change shown from step 1 on
    assert [row[0] for row in r["table"]] == ["0", "1"] and r["table"][0][4] == "" and "%" in r["table"][1][4]
    assert [int(row[1]) for row in r["table"]] == r["history_nodes"]
    assert len(r["ellipses_drawn"]) == 1 and r["ellipses_drawn"][0] > 10   # drawn before step 1 meshed
    assert r["size_mode"] == "Result" and r["mesh_nodes"] == r["history_nodes"][-1]
    assert r["buttons_after"] == [True, False]
    assert r["screenshot"] and os.path.getsize(shot) > 10000
    # cancelled while CalculiX ran: the event loop ran during the solve, ccx was killed,
    # the mesh and the last result stayed
    assert len(r["ccx_seen_while_solving"]) == 1 and len(r["ccx_seen_while_solving"][0]) == 1
    assert r["ccx_left_after_cancel"] == []
    assert r["cancel_returned"] is False and "cancelled" in r["cancel_error"] and "CalculiX" in r["cancel_error"]
    assert r["nodes_after_cancel"] and r["results_after_cancel"]
    assert r["panel_closed"] and r["active_with_result"]
