"""Running a macro in the real FreeCAD GUI under Xvfb, and the macro's side of reporting.

The test side (:func:`run_gui_macro`) starts ``freecad`` on a macro with the environment the
macros read (``ANISOMESH_GUI_RESULT``, ``ANISOMESH_GUI_SHOT``, ``ANISOMESH_TEST_DIR``) and
returns the JSON the macro wrote; the macro side (:func:`write_and_exit`) writes it and ends
FreeCAD, and :func:`active_when_selected` checks when a command is active.  No pytest at
import: the macros import this module inside FreeCAD.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess

HERE = os.path.dirname(os.path.abspath(__file__))


def run_gui_macro(macro: str, user_home: str, result: str, shot: str, timeout: float) -> dict:
    """Run ``macro`` (a file of this folder) in ``freecad`` under ``xvfb-run``; the findings
    it wrote to ``result`` (the test is skipped without xvfb-run or the GUI binary)."""
    import pytest

    if shutil.which("xvfb-run") is None or shutil.which("freecad") is None:
        pytest.skip("the FreeCAD GUI test needs xvfb-run and the freecad GUI binary")
    env = dict(os.environ, FREECAD_USER_HOME=user_home, ANISOMESH_GUI_RESULT=str(result),
               ANISOMESH_GUI_SHOT=shot, ANISOMESH_TEST_DIR=HERE, QTWEBENGINE_CHROMIUM_FLAGS="--no-sandbox")
    proc = subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 1400x900x24", "freecad",
                           os.path.join(HERE, macro)],
                          env=env, capture_output=True, text=True, encoding="utf-8", errors="replace",
                          timeout=timeout)
    assert os.path.exists(result), f"the macro wrote no result\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    with open(result, encoding="utf-8") as fh:
        r = json.load(fh)
    assert "error" not in r, r.get("error")
    return r


def active_when_selected(cmd, *selection) -> bool:
    """Macro side: whether the GUI command ``cmd`` is active once exactly ``selection`` (objects,
    or ``(object, subelement)`` pairs; none: an empty selection) is selected."""
    import FreeCADGui

    FreeCADGui.Selection.clearSelection()
    for item in selection:
        FreeCADGui.Selection.addSelection(*(item if isinstance(item, tuple) else (item,)))
    FreeCADGui.updateGui()
    return bool(cmd.isActive())


def write_and_exit(result: dict, path: str) -> None:
    """Macro side: write the findings as JSON to ``path`` and end FreeCAD at once."""
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(result, fh, indent=1)
    os._exit(0)
