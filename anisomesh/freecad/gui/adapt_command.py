"""GUI command "Adapt mesh to result": opens :class:`~.adapt_panel.AdaptPanel` on an analysis.

Active when one FEM analysis, or one FEM result of an analysis, is selected and that analysis
holds one anisomesh mesh object.
"""
from __future__ import annotations

import FreeCAD
import FreeCADGui

from .. import resources

NAME = "Anisomesh_AdaptToResult"


def selected_analysis():
    """The analysis of the one selected FEM analysis or result, else None."""
    sel = FreeCADGui.Selection.getSelection()
    if len(sel) != 1:
        return None
    obj = sel[0]
    if obj.isDerivedFrom("Fem::FemResultObject"):
        obj = next((p for p in obj.InList if p.isDerivedFrom("Fem::FemAnalysis")), None)
    return obj if obj is not None and obj.isDerivedFrom("Fem::FemAnalysis") else None


def _has_anisomesh(analysis) -> bool:
    return sum(getattr(getattr(o, "Proxy", None), "Type", "") == "Fem::FemMeshAnisomesh"
               for o in analysis.Group) == 1


class AdaptToResult:
    """Adapt the anisomesh mesh of the selected analysis to its CalculiX solution."""

    def GetResources(self):
        return {"Pixmap": resources.icon("adapt_to_result.svg"),
                "MenuText": "Adapt mesh to result",
                "ToolTip": "Solve with CalculiX, derive an anisotropic metric from the result, "
                           "remesh and solve again (select an analysis or a result)"}

    def IsActive(self) -> bool:
        if FreeCAD.ActiveDocument is None or FreeCADGui.Control.activeDialog():
            return False
        analysis = selected_analysis()
        return analysis is not None and _has_anisomesh(analysis)

    def Activated(self) -> None:
        from .adapt_panel import AdaptPanel
        FreeCADGui.Control.showDialog(AdaptPanel(selected_analysis()))


def register() -> None:
    """Add the command to FreeCADGui (idempotent)."""
    if NAME not in FreeCADGui.listCommands():
        FreeCADGui.addCommand(NAME, AdaptToResult())
