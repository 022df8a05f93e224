"""The README's Python API example runs as written and its mesh verifies."""
from __future__ import annotations

from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_example_runs(tmp_path, monkeypatch):
    text = README.read_text(encoding="utf-8")
    code = text.split("## Python API", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(tmp_path)                 # it saves part.vtk in the working folder
    scope: dict = {}
    exec(compile(code, str(README), "exec"), scope)
    assert scope["report"].ok
    assert (tmp_path / "part.vtk").stat().st_size > 1000
