"""The three plane FEM problems of the FEM bench, built as sketches.

Every problem is a 10 mm steel plate (E = 210000 MPa, nu = 0.3) in the sketch's XY plane,
meshed as shells (tria6 -> CalculiX S6), with one edge fixed and one edge loaded by a total
force; the quantity is the peak nodal von Mises stress in a disc around the stress
concentration (so that the singular corners of the fixed edge never count).  Lengths in mm,
forces in N, stresses in MPa.

* ``plate_hole``: FreeCAD's own FEM example ``material_nl_platewithhole`` (400 x 200 x 10 mm,
  hole of diameter 100 mm, 130 MPa tension), linear material.  Heywood's net-section factor
  ``Kt = 2 + (1 - d/W)^3`` gives a peak of about ``Kt * sigma_net`` = 552.5 MPa.
* ``edge_notches``: the same plate and load with two opposite semicircular edge notches of
  radius 25 mm at mid-length instead of the hole.
* ``l_bracket``: an L of 200 x 200 mm with 80 mm arms and a fillet of radius 10 mm in the
  re-entrant corner; top of the vertical arm fixed, 10 kN down on the end of the horizontal arm.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Sequence, Tuple

import numpy as np

THICKNESS = 10.0                 # mm
YOUNGS_MODULUS = "210000 MPa"
POISSON_RATIO = "0.30"

Point = Tuple[float, float]


@dataclass(frozen=True)
class Problem:
    """One bench problem.

    name/title: key and description; segments: the sketch profile as ``("line", a, b)`` and
    ``("arc", centre, radius, start_angle, end_angle)`` (radians, CCW) or ``("circle", centre,
    radius)`` items, sketch geometry ``i`` being ``segments[i]``; fixed/loaded: the sketch
    geometry index of the fixed and of the loaded edge; force: total load in N along
    ``direction`` (a unit vector in the sketch plane); features: sketch geometry indices of
    the stress-raising curves (where mesh regions and boundary layers go); peak_discs:
    ``(centre, radius)`` discs the peak is searched in; base_size: the plain element size a
    user starts from (mm); feature_radius: radius of the feature curves (mm);
    reference_peak: the converged peak (MPa) of the bench's reference run
    (``bench/results/fem/<name>.json``), for sanity checks that cannot afford a fine mesh.
    """

    name: str
    title: str
    segments: Tuple[tuple, ...]
    fixed: int
    loaded: int
    force: float
    direction: Point
    features: Tuple[int, ...]
    peak_discs: Tuple[Tuple[Point, float], ...]
    base_size: float
    feature_radius: float
    reference_peak: float
    notes: Dict[str, float] = field(default_factory=dict)

    def in_peak_region(self, xy: np.ndarray) -> np.ndarray:
        """Mask of the (n, 2) points (mm) inside one of the peak discs."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        inside = np.zeros(len(xy), dtype=bool)
        for (cx, cy), r in self.peak_discs:
            inside |= np.hypot(xy[:, 0] - cx, xy[:, 1] - cy) <= r
        return inside


def _plate_hole() -> Problem:
    L, W, d = 400.0, 200.0, 100.0
    sigma = 130.0
    kt = 2.0 + (1.0 - d / W) ** 3
    return Problem(
        "plate_hole", "plate 400 x 200 with a central hole d = 100, 130 MPa tension",
        (("line", (0, 0), (L, 0)), ("line", (L, 0), (L, W)), ("line", (L, W), (0, W)),
         ("line", (0, W), (0, 0)), ("circle", (L / 2, W / 2), d / 2)),
        fixed=3, loaded=1, force=sigma * W * THICKNESS, direction=(1.0, 0.0), features=(4,),
        peak_discs=(((L / 2, W / 2), 0.75 * d),), base_size=20.0, feature_radius=d / 2,
        reference_peak=567.40,
        notes={"heywood_peak": kt * sigma * W / (W - d)})


def _edge_notches() -> Problem:
    L, W, r = 400.0, 200.0, 25.0
    c = L / 2
    return Problem(
        "edge_notches", "plate 400 x 200 with two semicircular edge notches r = 25, 130 MPa tension",
        (("line", (0, 0), (c - r, 0)), ("arc", (c, 0), r, 0.0, math.pi), ("line", (c + r, 0), (L, 0)),
         ("line", (L, 0), (L, W)), ("line", (L, W), (c + r, W)), ("arc", (c, W), r, math.pi, 2 * math.pi),
         ("line", (c - r, W), (0, W)), ("line", (0, W), (0, 0))),
        fixed=7, loaded=3, force=130.0 * W * THICKNESS, direction=(1.0, 0.0), features=(1, 5),
        peak_discs=(((c, 0.0), 2 * r), ((c, W), 2 * r)), base_size=20.0, feature_radius=r,
        reference_peak=392.59)


def _l_bracket() -> Problem:
    A, B, r = 200.0, 80.0, 10.0
    return Problem(
        "l_bracket", "L bracket 200 x 200, arms 80, fillet r = 10 in the re-entrant corner, 10 kN shear",
        (("line", (0, 0), (A, 0)), ("line", (A, 0), (A, B)), ("line", (A, B), (B + r, B)),
         ("arc", (B + r, B + r), r, math.pi, 1.5 * math.pi), ("line", (B, B + r), (B, A)),
         ("line", (B, A), (0, A)), ("line", (0, A), (0, 0))),
        fixed=5, loaded=1, force=10000.0, direction=(0.0, -1.0), features=(3,),
        peak_discs=(((B + r, B + r), 3 * r),), base_size=10.0, feature_radius=r,
        reference_peak=365.38)


PROBLEMS: Dict[str, Callable[[], Problem]] = {
    "plate_hole": _plate_hole, "edge_notches": _edge_notches, "l_bracket": _l_bracket}


def problem(name: str) -> Problem:
    """The problem called ``name`` (a key of :data:`PROBLEMS`)."""
    if name not in PROBLEMS:
        raise KeyError(f"unknown FEM problem {name!r}; known: {', '.join(PROBLEMS)}")
    return PROBLEMS[name]()


def build_sketch(doc, p: Problem, name: str = "Profile"):
    """A ``Sketcher::SketchObject`` in ``doc`` holding ``p.segments`` (geometry ``i`` = segment ``i``)."""
    import FreeCAD
    import Part

    V = FreeCAD.Vector
    sk = doc.addObject("Sketcher::SketchObject", name)
    for seg in p.segments:
        kind = seg[0]
        if kind == "line":
            geo = Part.LineSegment(V(*seg[1], 0), V(*seg[2], 0))
        elif kind == "circle":
            geo = Part.Circle(V(*seg[1], 0), V(0, 0, 1), seg[2])
        else:
            geo = Part.ArcOfCircle(Part.Circle(V(*seg[1], 0), V(0, 0, 1), seg[2]), seg[3], seg[4])
        sk.addGeometry(geo, False)
    doc.recompute()
    return sk


def names(chosen: Sequence[str] = ()) -> List[str]:
    """The problem names to run: ``chosen`` (checked) or all of them."""
    for n in chosen:
        problem(n)
    return list(chosen) or list(PROBLEMS)
