"""GUI of the anisomesh workbench: commands, task panel, view provider, metric overlay.

The only modules of anisomesh that import FreeCADGui.  ``InitGui.py`` imports
:mod:`.commands` lazily from the workbench's ``Initialize``.  The view provider's module path
(``anisomesh.freecad.gui.viewprovider``) is stored in saved documents: keep it.
"""
