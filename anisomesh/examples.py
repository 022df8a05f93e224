"""Reference cases (docs/design.md section 8): functions returning ``(domain, metric)``.

Every case takes ``scale`` (default 1), which divides all sizes: ``scale=2`` asks for about
4 times as many triangles.  ``CASES`` maps the names used by the CLI and the benchmarks to
the functions (``shock_fine`` is ``shock(scale=10)``).  Coordinates are plain length units.
"""
from __future__ import annotations

from typing import Callable, Dict, Tuple

import numpy as np

from . import metric as am
from .geometry import Bezier, CircularArc, Domain, Segment

Case = Tuple[Domain, am.Metric]


def _polyline(*pts) -> list:
    """Closed chain of segments through ``pts``."""
    return [Segment(pts[k], pts[(k + 1) % len(pts)]) for k in range(len(pts))]


def shock(scale: float = 1.0) -> Case:
    """Unit square with a sinusoidal shock along ``phi = x - 0.5 - 0.25 sin(2 pi y) = 0``.

    Distance to the shock ``d = |phi| / |grad phi|`` (first order).  Size across the shock
    (along ``grad phi``): ``h1 = min(h_max, h_min + (h_max - h_min) d / 0.25)``, growing
    linearly from ``h_min = 0.005`` on the shock to ``h_max = 0.1`` at distance 0.25 and beyond
    (slope 0.38 < ln 1.5, so the default gradation leaves it unchanged across the shock);
    size along the shock ``h2 = h_max``.  All sizes are divided by ``scale``.
    """
    h_min, h_max, width = 0.005 / scale, 0.1 / scale, 0.25

    def sizes(x, y):
        gy = -0.5 * np.pi * np.cos(2.0 * np.pi * y)           # d phi / dy; d phi / dx = 1
        d = np.abs(x - 0.5 - 0.25 * np.sin(2.0 * np.pi * y)) / np.hypot(1.0, gy)
        h1 = np.minimum(h_max, h_min + (h_max - h_min) * d / width)
        return h1, h_max, np.arctan2(gy, 1.0)

    domain = Domain(_polyline((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)))
    return domain, am.from_sizes(sizes, label=f"shock(scale={scale:g})", h_min=h_min, h_max=h_max)


def shock_fine(scale: float = 1.0) -> Case:
    """:func:`shock` with all sizes divided by 10 (and by ``scale``)."""
    return shock(scale=10.0 * scale)


def boundary_layer_hole(scale: float = 1.0) -> Case:
    """``[0,4] x [0,2]`` minus the disk of radius 0.5 at (1, 1); boundary layer on the circle:
    normal size ``0.01 + 0.2 dist`` capped at the tangential size 0.1 (all divided by ``scale``)."""
    circle = CircularArc((1.0, 1.0), 0.5, 0.0, 2.0 * np.pi)
    curves = _polyline((0.0, 0.0), (4.0, 0.0), (4.0, 2.0), (0.0, 2.0)) + [circle]
    metric = am.intersect(am.constant(0.1 / scale, 0.1 / scale),
                          am.boundary_layer([circle], h_normal=0.01 / scale, h_tangent=0.1 / scale, growth=1.2))
    return Domain(curves), metric


def curves(scale: float = 1.0) -> Case:
    """Outer boundary of two segments, a circular arc (the half circle x >= 3 of radius 1 about
    (3, 1)) and a cubic Bezier (the top), with an internal circle (radius 0.4 about (1.2, 0.9),
    a hole by the nesting rule); constant metric stretched 10:1 at 30 degrees, sizes 0.25 along
    and 0.025 across (about 2.6k triangles at scale 1)."""
    outer = [
        Segment((0.0, 0.0), (3.0, 0.0)),
        CircularArc((3.0, 1.0), 1.0, -0.5 * np.pi, 0.5 * np.pi),
        Bezier([(3.0, 2.0), (2.0, 2.8), (1.0, 1.6), (0.0, 2.0)]),
        Segment((0.0, 2.0), (0.0, 0.0)),
    ]
    hole = CircularArc((1.2, 0.9), 0.4, 0.0, 2.0 * np.pi)
    return Domain(outer + [hole]), am.constant(0.25 / scale, 0.025 / scale, np.radians(30.0))


def uniform_iso(scale: float = 1.0) -> Case:
    """Unit disk, isotropic size 0.02 (divided by ``scale``)."""
    disk = CircularArc((0.0, 0.0), 1.0, 0.0, 2.0 * np.pi)
    h = 0.02 / scale
    return Domain([disk]), am.constant(h, h, 0.0)


def plate_with_hole(scale: float = 1.0) -> Case:
    """Plate 200 x 100 with a central hole of diameter 50 (the classic stress-concentration
    test piece, lengths in mm); boundary layer on the hole: normal size 0.2 growing by 1.15,
    tangential and far-field size 4 (all divided by ``scale``)."""
    hole = CircularArc((100.0, 50.0), 25.0, 0.0, 2.0 * np.pi)
    curves = _polyline((0.0, 0.0), (200.0, 0.0), (200.0, 100.0), (0.0, 100.0)) + [hole]
    metric = am.intersect(am.constant(4.0 / scale, 4.0 / scale),
                          am.boundary_layer([hole], h_normal=0.2 / scale, h_tangent=4.0 / scale, growth=1.15))
    return Domain(curves), metric


CASES: Dict[str, Callable[..., Case]] = {
    "shock": shock,
    "shock_fine": shock_fine,
    "boundary_layer_hole": boundary_layer_hole,
    "curves": curves,
    "uniform_iso": uniform_iso,
    "plate_with_hole": plate_with_hole,
}
