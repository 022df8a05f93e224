"""The addon installed as the Addon Manager installs it, then used in the real GUI under Xvfb.

The Addon Manager clones the repository into ``<user data>/Mod/<name>`` and does nothing else.
This test does the same for a fresh user (a new ``HOME``, no ``FREECAD_USER_HOME``, no
``PYTHONPATH``): it asks FreeCAD itself where that user's data folder is, clones the checkout's
committed HEAD there, starts the FreeCAD GUI, loads the workbench, meshes a sketch through the
workbench's command and task panel, and checks that everything came from the clone (the
package, its icons, its task panel form).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, "..", ".."))


def _clean_env(home: str) -> dict:
    """The environment of a new user: HOME set, no FreeCAD or Python path overrides."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("FREECAD_", "XDG_", "ANISOMESH_")) and k not in ("PYTHONPATH",)}
    env.update(HOME=home, QTWEBENGINE_CHROMIUM_FLAGS="--no-sandbox")
    return env


def _user_data_dir(env: dict, tmp_path) -> str:
    """``FreeCAD.getUserAppDataDir()`` for the user of ``env``, asked of freecadcmd."""
    out = tmp_path / "userdata.txt"
    code = f"import FreeCAD; open({str(out)!r}, 'w').write(FreeCAD.getUserAppDataDir())"
    subprocess.run(["freecadcmd", "-c", code], env=env, capture_output=True, timeout=120)
    assert out.exists(), "freecadcmd did not report the user data folder"
    return out.read_text()


@pytest.mark.gui
def test_addon_manager_style_clone_meshes_a_sketch_in_the_gui(tmp_path, out_dir):
    for tool in ("xvfb-run", "freecad", "freecadcmd", "git"):
        if shutil.which(tool) is None:
            pytest.skip(f"the Addon Manager install test needs {tool}")
    if not os.path.isdir(os.path.join(REPO, ".git")):
        pytest.skip(f"{REPO} is not a git checkout: nothing to clone as the Addon Manager does")
    home = tmp_path / "home"
    home.mkdir()
    env = _clean_env(str(home))
    mod = os.path.join(_user_data_dir(env, tmp_path), "Mod")
    clone = os.path.join(mod, "Anisomesh")
    os.makedirs(mod, exist_ok=True)
    subprocess.run(["git", "clone", "-q", "--no-local", REPO, clone], check=True, timeout=120)

    result = tmp_path / "gui.json"
    shot = os.path.join(out_dir, "addon_install_screenshot.png")
    # the macro (run from this folder) finds its helper module fc_gui.py through ANISOMESH_TEST_DIR
    env.update(ANISOMESH_GUI_RESULT=str(result), ANISOMESH_GUI_SHOT=shot, ANISOMESH_TEST_DIR=HERE)
    proc = subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 1400x900x24", "freecad",
                           os.path.join(HERE, "gui_macro.py")],
                          env=env, capture_output=True, text=True, encoding="utf-8",
                          errors="replace", timeout=300)
    assert result.exists(), f"the macro wrote no result\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    r = json.loads(result.read_text(encoding="utf-8"))
    assert "error" not in r, r.get("error")
    # everything came from the clone in the user's Mod folder
    assert os.path.realpath(r["anisomesh_file"]).startswith(os.path.realpath(clone) + os.sep), r["anisomesh_file"]
    assert r["icons_found"] and r["form_found"]
    assert os.path.realpath(r["workbench_icon"]).startswith(os.path.realpath(clone) + os.sep)
    # and the workbench's command meshed the sketch
    assert r["workbench"] == "AnisomeshWorkbench"
    assert r["active_with_sketch"] and r["mesh_object_created"] and r["task_panel_open"]
    assert r["mesh_ok"], r.get("panel_error")
    assert r["node_count"] > 50 and r["femmesh_nodes"] == r["node_count"]
    assert r["panel_results"].startswith("OK")
