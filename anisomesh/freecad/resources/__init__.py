"""Paths of the addon's resources (icons, task panel forms), shipped inside this package.

They live in the package (``anisomesh/freecad/resources/icons`` and ``.../ui``) so that every
way of installing finds them: a clone in FreeCAD's ``Mod`` folder (the Addon Manager's way), an
editable checkout and a non-editable ``pip install`` alike.  FreeCAD runs ``InitGui.py``
without ``__file__``, so the workbench finds its icons through this module.  Imports no FreeCAD.
"""
from __future__ import annotations

import os

ROOT = os.path.dirname(os.path.abspath(__file__))


def icon(name: str) -> str:
    """Absolute path of the icon ``icons/<name>`` (an SVG file)."""
    return os.path.join(ROOT, "icons", name)


def ui(name: str) -> str:
    """Absolute path of the Qt Designer form ``ui/<name>``."""
    return os.path.join(ROOT, "ui", name)
