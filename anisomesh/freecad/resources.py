"""Paths of the addon's resources (icons, task panel forms) in the checkout's ``resources/``.

FreeCAD runs ``InitGui.py`` without ``__file__``, so the workbench finds its icons through
this module's own location.  Imports no FreeCAD.
"""
from __future__ import annotations

import os

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", "resources"))


def icon(name: str) -> str:
    """Absolute path of ``resources/icons/<name>``."""
    return os.path.join(ROOT, "icons", name)


def ui(name: str) -> str:
    """Absolute path of ``resources/ui/<name>``."""
    return os.path.join(ROOT, "ui", name)
