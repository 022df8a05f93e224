"""The installable package carries what the FreeCAD workbench needs, and the Addon Manager's
manifest points at files that exist.

A non-editable ``pip install`` copies only the package, so the icons and the task panel form
must live inside it (``anisomesh/freecad/resources``); the Addon Manager clones the repository
and reads ``package.xml``, whose icon paths are relative to the workbench's subdirectory.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
ICONS = ("anisomesh.svg", "mesh_from_sketch.svg", "mesh_object.svg")
NS = {"p": "https://wiki.freecad.org/Package_Metadata"}


def test_package_xml_is_complete_and_its_icons_exist():
    root = ET.parse(os.path.join(REPO, "package.xml")).getroot()
    text = {tag: (root.find(f"p:{tag}", NS).text or "").strip()
            for tag in ("name", "description", "version", "freecadmin", "icon")}
    assert all(text.values()), text
    assert "example" not in ET.tostring(root, encoding="unicode")    # no placeholder addresses
    with open(os.path.join(REPO, "pyproject.toml"), encoding="utf-8") as fh:
        assert f'version = "{text["version"]}"' in fh.read()       # one version everywhere
    assert os.path.isfile(os.path.join(REPO, text["icon"]))
    wb = root.find("p:content/p:workbench", NS)
    sub = wb.find("p:subdirectory", NS).text.strip()
    assert os.path.isfile(os.path.join(REPO, sub, "InitGui.py"))
    assert wb.find("p:classname", NS).text.strip() == "AnisomeshWorkbench"
    assert os.path.isfile(os.path.join(REPO, sub, wb.find("p:icon", NS).text.strip()))
    python_deps = {d.text.strip() for d in root.findall("p:depend", NS) if d.get("type") == "python"}
    assert {"numpy", "scipy", "shapely"} <= python_deps


@pytest.mark.slow
def test_non_editable_install_ships_icons_and_form(tmp_path):
    """``pip install`` (not editable) into a folder; the installed resources module finds
    every icon and the form inside the installed copy, away from the checkout."""
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target",
                    str(target), REPO], check=True, timeout=600,
                   env=dict(os.environ, PIP_DISABLE_PIP_VERSION_CHECK="1"))
    code = ("import json, os; from anisomesh.freecad import resources as r; "
            f"print(json.dumps([r.ROOT] + [os.path.isfile(r.icon(n)) for n in {ICONS!r}]"
            " + [os.path.isfile(r.ui('taskpanel.ui'))]))")
    out = subprocess.run([sys.executable, "-c", code], cwd=str(tmp_path), check=True,
                         capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(target)))
    root, *found = json.loads(out.stdout)
    assert os.path.realpath(root).startswith(os.path.realpath(str(target)))
    assert all(found), found
