# anisomesh FreeCAD addon: application (non-GUI) initialisation.
#
# FreeCAD runs this file with exec(), without __file__, at start-up of both the GUI and
# freecadcmd.  Nothing needs registering for headless use: the mesh object is created with
# anisomesh.freecad.make_mesh_object() and documents restore it through its stored proxy
# module path (anisomesh.freecad.feature); the addon's folder is on sys.path, so that import works.
