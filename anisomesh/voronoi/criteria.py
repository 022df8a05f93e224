"""The refinement criteria: which triangles of the dual are violators, and why.

Pure functions of a triangle's sites, tensors and Voronoi vertex, apart from the refiner as
CGAL's ``Delaunay_mesh_criteria_2`` is apart from its mesher: they say what is bad, not what to
do about it (docs/design.md sections 1.8, 3.7).  A violator carries a bit set of
:data:`NO_VERTEX`, :data:`POOR`, :data:`SIZE`, :data:`WEDGE` and :data:`NONLOCAL`; poor angles
forced by small input angles are exempt (:func:`.corners.exempt_triangles`).
"""
from __future__ import annotations

from typing import List

import numpy as np

from .corners import InputAngle, exempt_triangles
from .predicates import dist2, in_wedge, metric_angles

#: the three sites have no acceptable common Voronoi vertex
NO_VERTEX = 1
#: an angle below the bound in one of the vertex metrics (and not exempt)
POOR = 2
#: the Voronoi radius exceeds the size bound
SIZE = 4
#: the Voronoi vertex lies outside a wedge of the triangle's edges (or an arc leaves it)
WEDGE = 8
#: a site is closer to the Voronoi vertex than the triangle's own sites: not dual
NONLOCAL = 16
#: name of each bit, in the order :func:`cause` prefers them
NAMES = ((NO_VERTEX, "no_vertex"), (POOR, "poor"), (WEDGE, "wedge"), (NONLOCAL, "nonlocal"), (SIZE, "size"))
#: what each bit means, for error messages, in bit order
DESCRIPTIONS = ((NO_VERTEX, "no Voronoi vertex"), (POOR, "poor angle"), (SIZE, "too large"),
                (WEDGE, "not wedged"), (NONLOCAL, "not Delaunay"))
#: relative tie of the local dual test: a site this much closer than the radius intrudes
TIE = 1e-9
#: round-off allowance of the angle bound (radians)
ANGLE_TOL = 1e-12


def nonlocal_edges(q: np.ndarray, r2: np.ndarray, ok: np.ndarray, opp: np.ndarray, P: np.ndarray,
                   M: np.ndarray) -> np.ndarray:
    """(k, 3) bool: the site ``opp[:, i]`` across edge i (-1: none) is closer, in its own
    metric, to the Voronoi vertex ``q`` than its radius ``r2``; rows without a vertex
    (``~ok``) are all False.  ``P``, ``M`` are the positions and tensors of all sites."""
    out = np.zeros(opp.shape, dtype=bool)
    for i in range(3):
        has = (opp[:, i] >= 0) & ok
        w = opp[has, i]
        out[has, i] = dist2(q[has], P[w], M[w]) < r2[has] * (1.0 - TIE)
    return out


def wedged(q: np.ndarray, Pt: np.ndarray, Mt: np.ndarray) -> np.ndarray:
    """(k,) bool: the vertex ``q`` lies in the wedges of all three edges of the triangles
    with sites ``Pt`` (k, 3, 2) and tensors ``Mt`` (k, 3, 2, 2)."""
    out = np.ones(len(q), dtype=bool)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        out &= in_wedge(q, Pt[:, i], Mt[:, i], Pt[:, j], Mt[:, j])
    return out


def poor(angles: np.ndarray, theta: float) -> np.ndarray:
    """(k,) bool: some angle of ``angles`` (k, 3 metrics, 3 vertices) is below ``theta``."""
    return (angles.min(axis=2) < theta - ANGLE_TOL).any(axis=1)


def flags(ok: np.ndarray, nonlocal_: np.ndarray, wedged_: np.ndarray, poor_: np.ndarray, exempt: np.ndarray,
          r2: np.ndarray, size_bound: float) -> np.ndarray:
    """int16 violation bits of triangles from the results of the tests above: ``ok`` has a
    Voronoi vertex (of squared radius ``r2``), ``nonlocal_`` (k, 3), ``wedged_``, ``poor_`` and
    ``exempt`` (k,)."""
    out = np.where(ok, 0, NO_VERTEX).astype(np.int16)
    out |= np.where(nonlocal_.any(axis=1), NONLOCAL, 0).astype(np.int16)
    out |= np.where(ok & ~wedged_, WEDGE, 0).astype(np.int16)
    out |= np.where(poor_ & ~exempt, POOR, 0).astype(np.int16)
    out |= np.where(ok & (r2 > size_bound ** 2), SIZE, 0).astype(np.int16)
    return out


def quality(T: np.ndarray, Pt: np.ndarray, Mt: np.ndarray, theta: float, small: List[InputAngle],
            triangle_curves) -> tuple:
    """``(poor, exempt)`` of triangles ``T`` (k, 3 site ids) with sites ``Pt`` and tensors
    ``Mt``: an angle below ``theta`` in a vertex metric, and all such angles forced by the
    small input angles ``small``.  ``triangle_curves()`` gives the (k, 3) input curve of each
    node (-1: none); it is called only when there are small angles."""
    angles = metric_angles(Pt, Mt)                    # (k, 3 metrics, 3 vertices)
    if small:
        exempt = exempt_triangles(T, angles, theta, small, triangle_curves())
    else:
        exempt = np.zeros(len(T), dtype=bool)
    return poor(angles, theta), exempt


def cause(flag: int) -> str:
    """The name of the first violation of ``flag`` in :data:`NAMES` order (for statistics)."""
    return next((name for bit, name in NAMES if flag & bit), "size")


def describe(flag: int) -> List[str]:
    """What the violations of ``flag`` mean, in bit order (for error messages)."""
    return [text for bit, text in DESCRIPTIONS if flag & bit]
