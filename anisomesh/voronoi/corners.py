"""Input angles measured in the metric, and the exemptions they justify.

Angles are scale-free but not affine-free: a right-angled corner of the domain can be a 10
degree angle in a 10:1 stretched metric.  An input angle is therefore measured, as the mesh's
angles are, by the metric of its apex (the tangents of the two curves mapped by F_apex).  A
corner whose angle inside the domain is below 60 degrees is a *small input angle*: Voronoi
refinement cannot remove the small triangle angles it forces, so the engine protects it with
concentric shells and the triangles it forces are exempt from the angle bound (docs/design.md
section 2.3).  The verifier uses the same definition.

An angle small in the metric on the side *away* from the domain (a right-angled corner of a
hole, seen by a metric stretched across it) needs the shells too, though it forces no
triangle: encroachment is measured through the hole, so sites on one curve encroach the
other's edges at the corner at every scale, and the splits cascade into the corner (a 0.02
wide slot under a 5:1 metric at 30 degrees: curve edges of 5e-6 until a split was refused).
Split on common shells, the sites of both curves stay clear of each other's edges.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, List, Sequence, Tuple

import numpy as np

from ..geometry.domain import SMALL_ANGLE


@dataclass(frozen=True)
class InputAngle:
    """The domain's angle at ``vertex`` between curve pieces ``piece_i`` and ``piece_j``.

    ``angle`` is in radians, measured by the apex metric, on the side inside the domain
    (``region``).  ``curves`` are the input curve ids of the two pieces.
    """

    vertex: int
    piece_i: int
    piece_j: int
    curves: Tuple[int, int]
    region: int
    angle: float


def _outgoing(domain, k: int, at_start: bool) -> np.ndarray:
    """Unit tangent of piece k leaving its start (or end) vertex, into the piece."""
    c = domain.curves[int(domain.piece_curve[k])]
    ta, tb = (float(x) for x in domain.piece_t[k])
    span = tb - ta
    # the derivative at the exact end can vanish for degenerate parametrisations; step inside
    for frac in (0.0, 1e-9, 1e-6, 1e-3):
        t = ta + frac * span if at_start else tb - frac * span
        d = np.asarray(c.derivative(t), dtype=float) * (1.0 if at_start else -1.0)
        n = float(np.hypot(*d))
        if n > 0:
            return d / n
    raise ValueError(f"curve {int(domain.piece_curve[k])} has no tangent at its end")


def input_angles(domain, metric, outside: bool = False) -> List[InputAngle]:
    """Every angle inside the domain between consecutive curve pieces around each vertex;
    with ``outside``, also those facing away from the domain (``region`` -1)."""
    incident: Dict[int, List[Tuple[int, bool]]] = {}
    for k, (va, vb) in enumerate(np.asarray(domain.piece_vertices, dtype=np.int64)):
        incident.setdefault(int(va), []).append((k, True))
        incident.setdefault(int(vb), []).append((k, False))
    verts = sorted(v for v, inc in incident.items() if len(inc) >= 2)
    if not verts:
        return []
    M = np.asarray(metric(np.asarray(domain.vertices, dtype=float)[verts]), dtype=float)
    out: List[InputAngle] = []
    for v, Mv in zip(verts, M):
        w, U = np.linalg.eigh(Mv)
        F = (U * np.sqrt(w)) @ U.T
        dirs = []
        for k, at_start in incident[v]:
            u = F @ _outgoing(domain, k, at_start)
            # region to the left of the outgoing direction
            left = domain.piece_left_region[k] if at_start else domain.piece_right_region[k]
            dirs.append((math.atan2(u[1], u[0]), k, int(left)))
        dirs.sort()
        for i, (a0, k0, left0) in enumerate(dirs):
            a1, k1, _ = dirs[(i + 1) % len(dirs)]
            ang = (a1 - a0) % (2 * math.pi)
            if len(dirs) == 2 and i == 1 and ang == 0.0:
                ang = 2 * math.pi
            if left0 < 0 and not outside:
                continue
            out.append(InputAngle(v, k0, k1, (int(domain.piece_curve[k0]), int(domain.piece_curve[k1])),
                                  left0, ang))
    return out


def small_input_angles(domain, metric, limit: float = SMALL_ANGLE, outside: bool = False) -> List[InputAngle]:
    """The input angles below ``limit`` (radians, default 60 degrees) in the apex metric
    (with ``outside``, also those facing away from the domain; see :func:`input_angles`)."""
    return [a for a in input_angles(domain, metric, outside) if a.angle < limit]


def corner_floor(phi: np.ndarray) -> np.ndarray:
    """The small-corner floor ``asin((sqrt 3 / 2) sin(phi / 2))`` (radians) of input angles
    ``phi``: the smallest angle Delaunay refinement with concentric shells leaves near a corner
    of angle phi (Shewchuk), which exempt triangles must still reach (docs/design.md 2.3)."""
    return np.arcsin(0.5 * math.sqrt(3.0) * np.sin(0.5 * np.minimum(phi, np.pi)))


def exempt_triangles(triangles: np.ndarray, angles: np.ndarray, theta: float, small: Sequence[InputAngle],
                     triangle_curves: np.ndarray) -> np.ndarray:
    """Which triangles owe their poor angles to a small input angle, and keep the floor.

    ``angles`` (n, 3 metrics, 3 vertices) are the triangles' angles in each vertex metric;
    ``triangle_curves`` (n, 3) gives the input curve of each triangle node (-1 for none).  A triangle is exempt
    when every poor angle (below ``theta``) is either at a small-angle apex, or opposite an
    edge joining nodes of the two curves that form one small angle (the edge between two
    concentric shell nodes), and its smallest angle in every metric reaches
    :func:`corner_floor` of the smallest input angle behind it (an apex of the triangle or a
    curve pair one of its edges spans).  A triangle below the floor stays poor and is refined:
    the floor is part of the guarantee, and exempting it would leave slivers next to corners
    that refinement with shells does remove.
    """
    n = len(triangles)
    if not small or not n:
        return np.zeros(n, dtype=bool)
    poor_at = (angles < theta - 1e-12).any(axis=1)                   # (n, 3) poor at vertex i
    phi = np.full(n, np.inf)
    apex_phi: Dict[int, float] = {}
    for a in small:
        apex_phi[a.vertex] = min(apex_phi.get(a.vertex, math.inf), a.angle)
    apex = np.isin(triangles, np.fromiter(apex_phi, dtype=np.int64))
    ok = apex.copy()
    for v, ang in apex_phi.items():
        at = (triangles == v).any(axis=1)
        phi[at] = np.minimum(phi[at], ang)
    pairs: Dict[Tuple[int, int], float] = {}
    for a in small:
        if a.curves[0] != a.curves[1]:
            p = (min(a.curves), max(a.curves))
            pairs[p] = min(pairs.get(p, math.inf), a.angle)
    if pairs:
        cu = triangle_curves
        for i in range(3):
            c1, c2 = cu[:, (i + 1) % 3], cu[:, (i + 2) % 3]
            lo, hi = np.minimum(c1, c2), np.maximum(c1, c2)
            opp = np.zeros(n, dtype=bool)
            for p, ang in pairs.items():
                spans = (lo == p[0]) & (hi == p[1])
                phi[spans] = np.minimum(phi[spans], ang)
                opp |= spans
            ok[:, i] |= opp
    floor_ok = angles.min(axis=(1, 2)) >= corner_floor(phi) + 1e-9
    return poor_at.any(axis=1) & ~(poor_at & ~ok).any(axis=1) & floor_ok
