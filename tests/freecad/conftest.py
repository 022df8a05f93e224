"""Set up real FreeCAD for the freecad test tier.

Runs under Debian's ``/usr/bin/python3`` (the CI: ``/usr/bin/python3 -m pytest tests/freecad``)
and under any Python 3.11 that can load FreeCAD's modules.  FreeCAD's lib folder, ``Mod/Fem``,
``Mod/Part``, ``Mod/Sketcher`` and ``Ext`` go on ``sys.path`` (found by
:mod:`anisomesh.freecad.locate`: known paths or ``dpkg -L freecad-python3``), and
``FREECAD_USER_HOME`` points at a temporary folder whose ``Mod/anisomesh`` is a symlink to this
checkout, so ``freecadcmd`` and the GUI load the workbench without installing it.  Every test
here is marked ``freecad``; they are all skipped, saying why, only when FreeCAD is not installed.
"""
from __future__ import annotations

import os
import shutil
import sys
import tempfile

import pytest

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
HERE = os.path.dirname(os.path.abspath(__file__))
for p in (REPO, HERE):
    if p not in sys.path:
        sys.path.insert(0, p)

from anisomesh.freecad import locate  # noqa: E402  (no FreeCAD import in this module)

_USER_HOME = tempfile.mkdtemp(prefix="anisomesh-fc-home-")
os.makedirs(os.path.join(_USER_HOME, "Mod"), exist_ok=True)
os.symlink(REPO, os.path.join(_USER_HOME, "Mod", "anisomesh"))
os.environ["FREECAD_USER_HOME"] = _USER_HOME

try:
    locate.ensure_freecad()
    import FreeCAD  # noqa: F401,E402
    SKIP_REASON = None
except ImportError as exc:  # FreeCAD not installed
    SKIP_REASON = f"FreeCAD is not installed (freecad-python3 not found: {exc})"


def pytest_collection_modifyitems(config, items):
    for item in items:
        if HERE in str(item.fspath):
            item.add_marker(pytest.mark.freecad)
            if SKIP_REASON:
                item.add_marker(pytest.mark.skip(reason=SKIP_REASON))


@pytest.fixture
def doc():
    """A new FreeCAD document, closed after the test."""
    import FreeCAD
    d = FreeCAD.newDocument("anisomesh_test")
    name = d.Name
    yield d
    if name in FreeCAD.listDocuments():
        FreeCAD.closeDocument(name)


@pytest.fixture(scope="session")
def out_dir():
    """The repository's out/freecad folder (pictures, screenshots, solver runs)."""
    path = os.path.join(REPO, "out", "freecad")
    os.makedirs(path, exist_ok=True)
    return path


@pytest.fixture(scope="session")
def user_home():
    """FREECAD_USER_HOME with Mod/anisomesh linked to the checkout."""
    return _USER_HOME


@pytest.fixture(scope="session")
def ccx_binary():
    """The CalculiX executable: ``ccx`` on PATH (Debian 12's calculix-ccx), else the wrapper of
    Debian 12's CalculiX that ``tools/setup-debian.sh`` unpacks into .deps/calculix on Debian 13,
    which has none.

    Without one the solver tests do not run, and say so in the test summary (``-rs``); with
    ``ANISOMESH_REQUIRE_CCX=1`` (CI) they fail instead.
    """
    path = shutil.which("ccx")
    if path is None:
        unpacked = os.path.join(REPO, ".deps", "calculix")
        path = shutil.which("ccx", path=unpacked)
        if path is not None:         # FEM's own lookups (ccx_run of 1.x) search PATH too
            os.environ["PATH"] = unpacked + os.pathsep + os.environ.get("PATH", "")
    if path is None:
        msg = ("CalculiX (ccx) NOT FOUND: the FEM solver test did NOT run. Install Debian's "
               "calculix-ccx, or run `make test` as root, which on Debian 13 (no calculix-ccx) "
               "unpacks Debian 12's into .deps/calculix")
        if os.environ.get("ANISOMESH_REQUIRE_CCX") == "1":
            pytest.fail(msg)
        pytest.skip(msg)
    return path
