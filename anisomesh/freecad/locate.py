"""Make FreeCAD importable from a plain Python interpreter.

``import FreeCAD`` needs the folder holding ``FreeCAD.so`` on ``sys.path``; FEM's Python
modules (``ObjectsFem``, ``femtools``) need FreeCAD's ``Mod/Fem`` too, and ``femtools.ccxtools``
needs PySide (FreeCAD's ``Ext`` folder and Debian's PySide2).  Inside FreeCAD (GUI or
``freecadcmd``) all of this is already set up and :func:`ensure_freecad` does nothing.
This module itself imports no FreeCAD, so it can run first.
"""
from __future__ import annotations

import glob
import os
import subprocess
import sys
from typing import List, Optional

#: Folders holding FreeCAD.so on common installs (Debian/Ubuntu package, AppImage-like trees).
_LIB_CANDIDATES = (
    "/usr/lib/freecad-python3/lib",
    "/usr/lib/freecad/lib",
    "/usr/local/lib/freecad/lib",
    "/opt/freecad/lib",
)
#: Folders holding FreeCAD's Mod/ and Ext/ (resource dirs).
_SHARE_CANDIDATES = ("/usr/share/freecad", "/usr/lib/freecad", "/usr/local/share/freecad",
                     "/opt/freecad")


def _from_dpkg() -> Optional[str]:
    """The folder of FreeCAD.so listed by ``dpkg -L freecad-python3`` (Debian), or None."""
    try:
        out = subprocess.run(["dpkg", "-L", "freecad-python3"], capture_output=True, text=True,
                             timeout=20).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    for line in out.splitlines():
        if line.endswith("/FreeCAD.so"):
            return os.path.dirname(line)
    return None


def find_lib_dir() -> Optional[str]:
    """The folder holding ``FreeCAD.so`` (or ``FreeCAD.pyd``), honouring ``$FREECAD_LIB``."""
    env = os.environ.get("FREECAD_LIB")
    candidates = ([env] if env else []) + list(_LIB_CANDIDATES)
    for d in candidates:
        if d and (glob.glob(os.path.join(d, "FreeCAD.so")) or glob.glob(os.path.join(d, "FreeCAD.pyd"))):
            return d
    return _from_dpkg()


def find_share_dir(lib_dir: Optional[str] = None) -> Optional[str]:
    """FreeCAD's resource folder (the one holding ``Mod/Fem``)."""
    candidates = list(_SHARE_CANDIDATES)
    if lib_dir:
        candidates.insert(0, os.path.dirname(lib_dir))
    for d in candidates:
        if os.path.isdir(os.path.join(d, "Mod", "Fem")):
            return d
    return None


def freecad_paths() -> List[str]:
    """Folders to put on ``sys.path``: lib dir first, then Mod/Fem, Mod/Part, Mod/Sketcher, Ext."""
    lib = find_lib_dir()
    if lib is None:
        return []
    paths = [lib]
    share = find_share_dir(lib)
    if share:
        paths += [os.path.join(share, p) for p in ("Mod/Fem", "Mod/Part", "Mod/Sketcher", "Ext")]
    return [p for p in paths if os.path.isdir(p)]


def ensure_freecad() -> None:
    """Put FreeCAD on ``sys.path`` unless it is importable already; raise ImportError if absent.

    Debian's PySide2 (for FEM's CalculiX tools) lives in the system dist-packages; that folder
    is *appended*, so a virtual environment's own numpy/scipy keep precedence.
    """
    if "FreeCAD" in sys.modules:
        return
    for p in reversed(freecad_paths()):
        if p not in sys.path:
            sys.path.insert(0, p)
    dist = "/usr/lib/python3/dist-packages"
    if os.path.isdir(os.path.join(dist, "PySide2")) and dist not in sys.path:
        sys.path.append(dist)
    import FreeCAD  # noqa: F401  (raises ImportError with FreeCAD's own message if missing)
