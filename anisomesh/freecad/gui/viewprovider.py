"""View provider of the anisomesh mesh object: icon, double click opens the task panel.

Stored in saved documents as ``anisomesh.freecad.gui.viewprovider.ViewProviderAnisoMesh``.
"""
from __future__ import annotations

import FreeCADGui

from .. import resources


class ViewProviderAnisoMesh:
    """Proxy of the ``FemGui::ViewProviderFemMeshPython`` of an anisomesh mesh object."""

    def __init__(self, vobj):
        vobj.Proxy = self

    def attach(self, vobj) -> None:
        self.Object = vobj.Object

    def getIcon(self) -> str:
        return resources.icon("mesh_object.svg")

    def claimChildren(self):
        """The FEM mesh regions of the mesh object show under it, as under FEM's Gmsh mesh."""
        return list(getattr(self.Object, "MeshRegionList", []) or [])

    def setEdit(self, vobj, mode=0) -> bool:
        if mode != 0:
            return False
        from .taskpanel import TaskPanel
        FreeCADGui.Control.showDialog(TaskPanel(vobj.Object))
        return True

    def unsetEdit(self, vobj, mode=0) -> bool:
        FreeCADGui.Control.closeDialog()
        return True

    def doubleClicked(self, vobj) -> bool:
        if FreeCADGui.Control.activeDialog():
            return False
        vobj.Document.setEdit(vobj.Object.Name)
        return True

    def __getstate__(self):
        return None

    def __setstate__(self, state):
        return None
