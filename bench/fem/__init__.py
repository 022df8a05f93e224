"""FEM accuracy per node: real FreeCAD FEM + CalculiX problems, peak von Mises against node count.

``python3 -m bench fem --out bench/results/fem`` (run under FreeCAD's Python, ``/usr/bin/python3``
on Debian) builds three plane problems as sketches (:mod:`bench.fem.problems`), meshes each
with FreeCAD's own Gmsh mesh object and with anisomesh's mesh object at a series of sizes
(:mod:`bench.fem.meshers`), solves every mesh with CalculiX through FEM's ``ccxtools`` with the
same material, thickness, constraints and load (:mod:`bench.fem.analysis`), and reports how many
nodes each mesher setting needs for 1% and 0.5% error in the peak von Mises stress against a
reference from a refinement sequence (:mod:`bench.fem.reference`, :mod:`bench.fem.report`).
Unlike the rest of ``bench`` it needs FreeCAD, CalculiX (``ccx``) and Debian's ``gmsh`` binary,
not the pip environment.
"""
