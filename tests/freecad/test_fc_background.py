"""Meshing in a worker thread (what the task panel does): Part curves evaluated off the GUI thread.

``sketch.Geometry`` hands out copies of the sketch's Part geometry, so the curves a worker
evaluates belong to it alone; these tests change and recompute the sketch and evaluate Part
geometry in the main thread while the worker meshes every sketch geometry type, and expect
the very mesh the main thread makes by itself.
"""
from __future__ import annotations

import time

import numpy as np
import pytest

import FreeCAD
import Part

from anisomesh.errors import Cancelled
from anisomesh.freecad import mesh_sketch
from anisomesh.freecad.api import finish_mesh
from anisomesh.freecad.background import BackgroundMesh
from anisomesh.freecad.settings import MeshSettings
from anisomesh.freecad.sketch import read_sketch

from fc_sketches import all_types_sketch

V = FreeCAD.Vector
SETTINGS = MeshSettings(h1=2.5, h2=1.0, angle=20.0, order=2)


def test_sketch_geometry_is_a_copy(doc):
    sk, geo = all_types_sketch(doc)
    sg = read_sketch(sk)
    line = sg.curve_of_geometry(geo["LineSegment"])
    before = line.point(line.t0).copy()
    move = getattr(sk, "movePoint", None) or sk.moveGeometry      # 1.1 renamed movePoint
    move(geo["LineSegment"], 1, V(81, 41, 0))                   # the sketch changes, the copy does not
    doc.recompute()
    assert tuple(sk.Geometry[geo["LineSegment"]].StartPoint)[:2] != tuple(before)
    np.testing.assert_array_equal(line.point(line.t0), before)


def test_worker_mesh_equals_the_main_thread_mesh_while_the_document_changes(doc):
    sk, geo = all_types_sketch(doc)
    reference = mesh_sketch(sk, SETTINGS)
    job = BackgroundMesh(read_sketch(sk), SETTINGS)
    job.start()
    rounds, other = 0, Part.Circle(V(0, 0, 0), V(0, 0, 1), 3.0)
    while job.running:           # the main thread meanwhile edits the sketch and uses Part
        k = sk.addGeometry(Part.LineSegment(V(200, 0, 0), V(210, 5 + rounds % 7, 0)), False)
        doc.recompute()
        sum(other.value(0.1 * j).x for j in range(50))
        sk.delGeometry(k)
        doc.recompute()
        rounds += 1
        time.sleep(0.002)
    assert rounds >= 5           # the main thread ran all along
    result = finish_mesh(sk, job.sketch_geometry, SETTINGS, job.outcome())
    a, b = reference.mesh, result.mesh
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.triangles, b.triangles)
    assert result.femmesh.NodeCount == reference.femmesh.NodeCount
    assert result.edge_names == reference.edge_names
    assert result.min_metric_angle == reference.min_metric_angle


def test_cancel_stops_the_worker(doc):
    sk, _ = all_types_sketch(doc)
    job = BackgroundMesh(read_sketch(sk), MeshSettings(h1=0.3, h2=0.3))
    job.start()
    while job.fraction == 0.0 and job.running:
        time.sleep(0.005)
    start = time.perf_counter()
    job.cancel()
    assert job.wait(60) and time.perf_counter() - start < 20
    with pytest.raises(Cancelled):
        job.outcome()
