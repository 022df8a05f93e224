"""GUI commands of the anisomesh workbench."""
from __future__ import annotations

import FreeCAD
import FreeCADGui

from .. import resources
from . import adapt_command

#: Command names, in toolbar/menu order.
COMMANDS = ["Anisomesh_MeshFromSketch", "Anisomesh_MeshRegion", adapt_command.NAME]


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


def selected_mesh_object():
    """The selected anisomesh mesh object when exactly one object is selected, else None."""
    sel = FreeCADGui.Selection.getSelection()
    if len(sel) == 1 and getattr(getattr(sel[0], "Proxy", None), "Type", "") == "Fem::FemMeshAnisomesh":
        return sel[0]
    return None


class MeshRegion:
    """Add a FEM mesh region to the selected anisomesh mesh object and open FEM's own region
    panel (references and element size): FEM's *FEM mesh region* command is active on Gmsh
    meshes only, while its regions are what our mesh object reads (:mod:`..regions`)."""

    def GetResources(self):
        return {"Pixmap": "FEM_MeshRegion",
                "MenuText": "Mesh region",
                "ToolTip": "Add a FEM mesh region (a finer size on chosen edges or vertices, graded "
                           "back to the base size) to the selected anisomesh mesh object"}

    def IsActive(self) -> bool:
        return (FreeCAD.ActiveDocument is not None and not FreeCADGui.Control.activeDialog()
                and selected_mesh_object() is not None)

    def Activated(self) -> None:
        import ObjectsFem
        obj = selected_mesh_object()
        doc = obj.Document
        doc.openTransaction("Mesh region")
        # a start value the panel shows: half the smaller base size
        size = 0.5 * min(float(obj.H1.Value), float(obj.H2.Value))
        region = ObjectsFem.makeMeshRegion(doc, obj, size, "MeshRegion")
        doc.commitTransaction()
        FreeCADGui.Selection.clearSelection()
        FreeCADGui.getDocument(doc.Name).setEdit(region.Name)


def register() -> None:
    """Add the commands to FreeCADGui (idempotent)."""
    if "Anisomesh_MeshFromSketch" not in FreeCADGui.listCommands():
        FreeCADGui.addCommand("Anisomesh_MeshFromSketch", MeshFromSketch())
    if "Anisomesh_MeshRegion" not in FreeCADGui.listCommands():
        FreeCADGui.addCommand("Anisomesh_MeshRegion", MeshRegion())
    adapt_command.register()
