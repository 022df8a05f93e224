"""GUI commands of the anisomesh workbench."""
from __future__ import annotations

import FreeCAD
import FreeCADGui

from .. import resources
from . import adapt_command

#: Command names, in toolbar/menu order.
COMMANDS = ["Anisomesh_MeshFromSketch", adapt_command.NAME]


def selected_sketch():
    """The selected ``Sketcher::SketchObject`` when exactly one is selected, else None."""
    sel = [o for o in FreeCADGui.Selection.getSelection() if o.isDerivedFrom("Sketcher::SketchObject")]
    return sel[0] if len(sel) == 1 else None


class MeshFromSketch:
    """Create an anisomesh mesh object of the selected sketch and open its task panel."""

    def GetResources(self):
        return {"Pixmap": resources.icon("mesh_from_sketch.svg"),
                "MenuText": "Anisotropic mesh from sketch",
                "ToolTip": "Mesh the selected sketch with an anisotropic, guaranteed-quality "
                           "triangle mesh (FEM mesh object; joins the active analysis)"}

    def IsActive(self) -> bool:
        return FreeCAD.ActiveDocument is not None and selected_sketch() is not None

    def Activated(self) -> None:
        from ..objects import make_mesh_object
        sketch = selected_sketch()
        doc = sketch.Document
        doc.openTransaction("Anisotropic mesh from sketch")
        obj = make_mesh_object(sketch)
        doc.commitTransaction()
        FreeCADGui.Selection.clearSelection()
        FreeCADGui.getDocument(doc.Name).setEdit(obj.Name)


def register() -> None:
    """Add the commands to FreeCADGui (idempotent)."""
    if "Anisomesh_MeshFromSketch" not in FreeCADGui.listCommands():
        FreeCADGui.addCommand("Anisomesh_MeshFromSketch", MeshFromSketch())
    adapt_command.register()
