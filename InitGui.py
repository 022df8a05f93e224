# anisomesh FreeCAD addon: registers the "Anisomesh" workbench.
#
# FreeCAD runs this file with exec(), without __file__; resources are found through the
# anisomesh.freecad.resources module.  GUI modules are imported lazily in Initialize().


class AnisomeshWorkbench(Workbench):  # noqa: F821  (Workbench is provided by FreeCAD)
    """Anisotropic, guaranteed-quality triangle meshes of sketches for FEM."""

    MenuText = "Anisomesh"
    ToolTip = "Anisotropic triangle meshes of sketches for FEM analyses"

    def __init__(self):
        from anisomesh.freecad import resources
        self.__class__.Icon = resources.icon("anisomesh.svg")

    def Initialize(self):
        from anisomesh.freecad.gui import commands
        commands.register()
        self.appendToolbar("Anisomesh", commands.COMMANDS)
        self.appendMenu("Anisomesh", commands.COMMANDS)

    def GetClassName(self):
        return "Gui::PythonWorkbench"


Gui.addWorkbench(AnisomeshWorkbench())  # noqa: F821  (Gui is provided by FreeCAD)
