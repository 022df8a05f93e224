"""The command line's ``adapt`` on a saved document with a real CalculiX analysis."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import FreeCAD
import Fem

from conftest import REPO
from fc_analyses import plate_analysis


def run_cli(args, cwd):
    path = os.pathsep.join(p for p in (REPO, os.environ.get("PYTHONPATH")) if p)
    return subprocess.run([sys.executable, "-m", "anisomesh.freecad.cli"] + args, cwd=cwd,
                          env=dict(os.environ, PYTHONPATH=path), capture_output=True, text=True,
                          encoding="utf-8", errors="replace", timeout=600)


def test_cli_adapt_prints_steps_and_history_saves_and_writes(doc, ccx_binary, tmp_path):
    plate_analysis(doc, h1=20.0, h2=20.0, order=2)
    path = str(tmp_path / "plate.FCStd")
    doc.saveAs(path)
    FreeCAD.closeDocument(doc.Name)                    # reopened below, after the command ran
    inp, history = str(tmp_path / "plate.inp"), str(tmp_path / "history.json")
    out = run_cli(["adapt", path, "--analysis", "Analysis", "--field", "vonMises", "--target-nodes", "400",
                   "--iterations", "1", "--work-dir", str(tmp_path / "ccx"), "-o", inp,
                   "--history", history], tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "step 0: solving with CalculiX" in out.stdout and "step 1: deriving the metric" in out.stdout
    assert "peak vonMises" in out.stdout and f"wrote {inp}" in out.stdout
    steps = json.load(open(history))["steps"]
    assert [s["step"] for s in steps] == [0, 1] and all(s["verified"] for s in steps)
    assert Fem.read(inp).NodeCount == steps[-1]["nodes"]
    saved = FreeCAD.openDocument(path)
    try:
        mesh = saved.getObject("AnisoMesh")
        assert mesh.SizeMode == "Result" and mesh.FemMesh.NodeCount == steps[-1]["nodes"]
    finally:
        FreeCAD.closeDocument(saved.Name)
    # bad input: exit 2, the message names what is missing; the document is left alone
    missing = run_cli(["adapt", path, "--analysis", "NoSuchAnalysis"], tmp_path)
    assert missing.returncode == 2 and "NoSuchAnalysis" in missing.stderr
    bad = run_cli(["adapt", path, "--field", "vonMises +", "--iterations", "1",
                   "--work-dir", str(tmp_path / "ccx")], tmp_path)
    assert bad.returncode == 2 and "vonMises +" in bad.stderr, bad.stderr[-2000:]
