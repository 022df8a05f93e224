"""Read a ``Sketcher::SketchObject`` into anisomesh curves and a :class:`anisomesh.Domain`.

Every non-construction geometry is read in the sketch plane: curves become :class:`PartCurve`
objects evaluated by the Part kernel, ``Part.Point`` geometries become embedded sites.  The
sketch's global placement maps sketch ``(x, y, 0)`` to document coordinates; FEM nodes are
written through it.  Errors from :class:`anisomesh.Domain` (whose fields hold the indices of its
curve list) are re-raised as :class:`SketchError` naming the *sketch geometry* indices and what
is wrong.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Optional, Sequence, Tuple

import numpy as np

import FreeCAD

from ..errors import GeometryError, IntersectionError, NoRegionError
from .curves import CURVE_TYPES, PartCurve


class SketchError(GeometryError):
    """A sketch cannot be meshed; ``geometry`` holds the sketch geometry indices concerned.

    ``point`` is an ``(x, y)`` in sketch coordinates where the problem is, or None.
    """

    def __init__(self, message: str, geometry: Sequence[int] = (),
                 point: Optional[Sequence[float]] = None):
        super().__init__(message, curve=geometry[0] if geometry else None)
        self.geometry = tuple(int(g) for g in geometry)
        self.point = None if point is None else tuple(float(c) for c in point)


@dataclass
class SketchGeometry:
    """What a sketch contributes to meshing, in sketch coordinates.

    ``curves[k].geo_index`` is the sketch geometry index of curve ``k``; ``points`` (n, 2) are
    the non-construction sketch points, ``point_geo[j]`` their geometry indices;
    ``placement`` maps sketch coordinates to global ones.
    """

    curves: List[PartCurve]
    points: np.ndarray
    point_geo: List[int]
    placement: "FreeCAD.Placement"
    label: str = ""
    curve_geo: List[int] = field(init=False)

    def __post_init__(self) -> None:
        self.curve_geo = [c.geo_index for c in self.curves]

    def curve_of_geometry(self, geo_index: int) -> PartCurve:
        """The curve read from sketch geometry ``geo_index`` (SketchError if there is none)."""
        for c in self.curves:
            if c.geo_index == geo_index:
                return c
        raise SketchError(f"sketch {self.label!r}: geometry {geo_index} is not a non-construction "
                          f"curve (curves are {self.curve_geo})", geometry=(geo_index,))

    def to_global(self, xy: np.ndarray) -> np.ndarray:
        """Map (n, 2) sketch-plane points to (n, 3) global coordinates through the placement."""
        m = self.placement.toMatrix()
        a = np.array([[m.A11, m.A12, m.A14], [m.A21, m.A22, m.A24], [m.A31, m.A32, m.A34]])
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        return xy @ a[:, :2].T + a[:, 2]


def _is_construction(sketch, i: int) -> bool:
    if hasattr(sketch, "getConstruction"):
        return bool(sketch.getConstruction(i))
    return bool(sketch.GeometryFacadeList[i].Construction)  # pragma: no cover - older API


def _global_placement(sketch) -> "FreeCAD.Placement":
    if hasattr(sketch, "getGlobalPlacement"):
        return sketch.getGlobalPlacement()
    return sketch.Placement  # pragma: no cover - older API


def defining_external_geometry(sketch) -> List[Tuple[int, object]]:
    """``(geometry index, Part geometry)`` of the sketch's external geometry marked *defining*.

    FreeCAD 1.1 lets external geometry be part of the profile (it then appears in
    ``sketch.Shape``); walking ``sketch.Geometry`` alone would miss it.  External geometry is
    numbered as Sketcher does, -3, -4, ... (``ExternalGeo[2:]``; -1 and -2 are the axes), and is
    in sketch coordinates like ``Geometry``.  FreeCAD 0.20 has no ``ExternalGeo`` property and
    1.0 cannot mark geometry defining from its GUI; both give an empty list or only what is
    flagged.
    """
    external = list(getattr(sketch, "ExternalGeo", None) or [])[2:]
    if not external:
        return []
    import Sketcher
    return [(-3 - k, g) for k, g in enumerate(external)
            if Sketcher.ExternalGeometryFacade(g).testFlag("Defining")]


def read_sketch(sketch) -> SketchGeometry:
    """Read every non-construction geometry of ``sketch``, and its defining external geometry
    (FreeCAD 1.1, :func:`defining_external_geometry`).

    Raises :class:`SketchError` for a geometry type that cannot be meshed, naming its index.
    """
    if not (hasattr(sketch, "Geometry") and hasattr(sketch, "TypeId")
            and sketch.TypeId.startswith("Sketcher::SketchObject")):
        raise SketchError(f"{getattr(sketch, 'Label', sketch)!r} is not a Sketcher::SketchObject")
    curves: List[PartCurve] = []
    points: List[Tuple[float, float]] = []
    point_geo: List[int] = []
    for i, g in enumerate(sketch.Geometry):
        if _is_construction(sketch, i):
            continue
        name = type(g).__name__
        if name == "Point":
            points.append((float(g.X), float(g.Y)))
            point_geo.append(i)
        elif name in CURVE_TYPES:
            curves.append(PartCurve(g, i))
        else:
            raise SketchError(f"sketch {sketch.Label!r}: geometry {i} is a {name}, which cannot be "
                              f"meshed (supported: {', '.join(CURVE_TYPES)}, Point)", geometry=(i,))
    curves += [PartCurve(g, i) for i, g in defining_external_geometry(sketch)
               if type(g).__name__ in CURVE_TYPES]
    if not curves:
        raise SketchError(f"sketch {sketch.Label!r} has no non-construction curves to mesh")
    pts = np.array(points, dtype=float).reshape(-1, 2)
    return SketchGeometry(curves, pts, point_geo, _global_placement(sketch), sketch.Label)


def dangling_ends(sg: SketchGeometry, rtol: float = 1e-7) -> List[Tuple[int, Tuple[float, float]]]:
    """Curve ends joined to no other curve end: ``[(geo_index, (x, y)), ...]``.

    Closed curves (full circles, ellipses, periodic splines) have no ends.  Two ends are joined
    when closer than ``rtol`` times the sketch's size.
    """
    ends, owner = [], []
    for c in sg.curves:
        a, b = c.point(c.t0), c.point(c.t1)
        ends += [a, b]
        owner += [c.geo_index, c.geo_index]
    ends = np.array(ends)
    tol = rtol * _size(sg)
    d = np.hypot(*(ends[:, None, :] - ends[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    # the two ends of one closed curve coincide: that is not a join
    for k in range(0, len(ends), 2):
        if d[k, k + 1] <= tol:
            d[k, k + 1] = d[k + 1, k] = -1.0
    out = []
    for k in range(len(ends)):
        row = d[k]
        if row.max() < 0:  # closed curve
            continue
        if not np.any((row >= 0) & (row <= tol)):
            out.append((owner[k], (float(ends[k, 0]), float(ends[k, 1]))))
    return out


def _at(p: Sequence[float]) -> str:
    return f"({p[0]:.6g}, {p[1]:.6g})"


def _meeting(a: PartCurve, b: PartCurve, p: np.ndarray, tol: float) -> str:
    """How curves ``a`` and ``b`` meet at ``p``, away from a shared end (the fields of the
    Domain's IntersectionError): a T-junction when ``p`` is an end of one curve only, an
    overlap (or touch) when their tangents there are parallel, else a crossing."""
    at_end = [min(np.hypot(*(c.point(t) - p)) for t in (c.t0, c.t1)) <= tol for c in (a, b)]
    if at_end[0] != at_end[1]:
        end, other = (a, b) if at_end[0] else (b, a)
        return (f"the end of {end.describe()} at {_at(p)} lies on {other.describe()} (a T-junction): "
                f"split geometry {other.geo_index} there so that the curves share an end point")
    da, db = (np.asarray(c.derivative(c.project(p)), dtype=float) for c in (a, b))
    sin = abs(da[0] * db[1] - da[1] * db[0]) / max(np.hypot(*da) * np.hypot(*db), 1e-300)
    how = "overlap or touch" if sin < 1e-3 else "cross"
    return (f"{a.describe()} and {b.describe()} {how} at {_at(p)}; curves may only meet at their "
            "end points")


def _size(sg: SketchGeometry) -> float:
    """The sketch's extent: the largest side of the bounding box of its curves' ends."""
    ends = np.array([c.point(t) for c in sg.curves for t in (c.t0, c.t1)])
    return max(float(np.ptp(ends, axis=0).max()), 1e-300)


def _open_profile(label: str, sg: SketchGeometry, loose) -> SketchError:
    """The error of an open profile: the loose ends, and how far apart the closest two are."""
    where = "; ".join(f"the end of geometry {g} at {_at(p)}" for g, p in loose)
    gap = ""
    if len(loose) > 1:
        xy = np.array([p for _, p in loose])
        d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
        gap = f" (the closest two loose ends are {d[np.triu_indices(len(xy), 1)].min():.3g} apart)"
    return SketchError(f"{label}: open profile, no closed region to mesh: {where} is joined to no "
                       f"other geometry{gap}", geometry=[g for g, _ in loose], point=loose[0][1])


def build_domain(sg: SketchGeometry):
    """The :class:`anisomesh.Domain` of the sketch, with errors naming sketch geometry indices.

    Raises :class:`SketchError` (``geometry``: the indices concerned, ``point``: where, in
    sketch coordinates) for curves that cross, overlap, meet in a T-junction or intersect
    themselves, for an open profile (naming the geometry whose end is loose), and for invalid
    single curves.  The messages are built from the Domain errors' fields (curve indices and
    point), mapped to the sketch's geometry; where a field is all the Domain gives (a single
    invalid curve), its own explanation follows the sketch geometry's name.
    """
    from ..geometry.domain import Domain

    label = f"sketch {sg.label!r}"
    try:
        return Domain(sg.curves, [tuple(p) for p in sg.points])
    except IntersectionError as exc:
        a, b = (sg.curves[c] for c in exc.curves[:2])
        p = np.asarray(exc.point, dtype=float)
        what = (f"{a.describe()} intersects itself at {_at(p)}" if a is b
                else _meeting(a, b, p, 1e-7 * _size(sg)))
        raise SketchError(f"{label}: {what} (sketch coordinates)",
                          geometry=sorted({a.geo_index, b.geo_index}), point=exc.point) from exc
    except NoRegionError as exc:
        loose = dangling_ends(sg)
        if loose:
            raise _open_profile(label, sg, loose) from exc
        raise SketchError(f"{label}: the curves bound no closed region to mesh") from exc
    except GeometryError as exc:
        if exc.curve is not None and 0 <= exc.curve < len(sg.curves):
            c = sg.curves[exc.curve]
            raise SketchError(f"{label}: {c.describe()} cannot be meshed: {exc}",
                              geometry=(c.geo_index,)) from exc
        raise SketchError(f"{label}: {exc}") from exc


def geometry_near(sg: SketchGeometry, global_point) -> int:
    """Sketch geometry index of the curve nearest to a *global* point (e.g. the middle of an
    edge the user selected on the sketch's or the face's shape)."""
    inv = sg.placement.inverse()
    q = inv.multVec(FreeCAD.Vector(*global_point))
    xy = np.array([q.x, q.y])
    d = [float(c.distance(xy)) for c in sg.curves]
    return sg.curves[int(np.argmin(d))].geo_index
