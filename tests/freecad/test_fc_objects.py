"""The document objects without the GUI: object modules hold proxies only, a factory makes them.

FEM's pattern (``ObjectsFem.py``): the modules whose paths saved documents store import no GUI
module and never look at ``FreeCAD.GuiUp``; :mod:`anisomesh.freecad.objects` creates the
objects and, in the GUI, their view providers.
"""
from __future__ import annotations

import ast
import os

import anisomesh.freecad as fc
from anisomesh.freecad import face, feature, objects

GUI_MODULES = ("FreeCADGui", "FemGui", "PySide", "pivy")


def gui_references(module) -> list:
    """Imports of GUI modules (also relative ``.gui``) and uses of ``GuiUp`` in ``module``'s source."""
    with open(module.__file__, encoding="utf-8") as fh:
        tree = ast.parse(fh.read())
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [a.name for a in node.names if a.name.split(".")[0] in GUI_MODULES]
        elif isinstance(node, ast.ImportFrom):
            name = ("." * node.level) + (node.module or "")
            if (node.module or "").split(".")[0] in GUI_MODULES or ".gui" in name or name.startswith("gui"):
                found.append(name)
        elif isinstance(node, ast.Attribute) and node.attr == "GuiUp":
            found.append("GuiUp")
    return found


def test_object_modules_hold_no_gui_code():
    for module in (feature, face):
        assert gui_references(module) == [], os.path.basename(module.__file__)
    assert "GuiUp" in gui_references(objects)     # the factory is where the GUI side is made


def test_factory_is_the_public_entry_point_and_proxies_keep_their_stored_paths(doc):
    from fc_sketches import lines_arcs_sketch
    assert fc.make_mesh_object is objects.make_mesh_object
    obj = fc.make_mesh_object(lines_arcs_sketch(doc), h1=4.0, h2=4.0, analysis=None)
    assert (type(obj.Proxy).__module__, type(obj.Proxy).__name__) == ("anisomesh.freecad.feature", "AnisoMesh")
    proxy = type(obj.Shape.Proxy)
    assert (proxy.__module__, proxy.__name__) == ("anisomesh.freecad.face", "SketchFace")
