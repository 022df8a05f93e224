"""Expected triangle count of a metric over a domain: ``∫ sqrt(det M) dA / (sqrt(3)/4)``.

A unit equilateral triangle in the metric has area ``sqrt(3)/4`` in metric space, and an
area element ``dA`` has metric area ``sqrt(det M) dA``; so the integral is the number of
unit triangles the metric asks for.

Quadrature: per polygon, horizontal lines at the centres of rows cut the polygon into
intervals (exact even-odd crossings of the rings); each row is split into cells, and each
cell contributes ``f(centre of its inside part) * inside length * row height``.  Rows and
cells follow the metric, not a uniform lattice: they lie between the lines of a graded
metric's own grid (one metric unit apart, growing at the gradation rate away from fine
sizes), or of lines placed the same way from a probe of the metric, merged with a few
uniform intervals; the first level takes every k-th of these lines (about
``START_LINES`` per axis), and the lines are doubled until two successive levels agree
within ``rtol`` (2 %).  The work follows the number of lines, not the bounding box over the finest
size: a 1e-7 layer along a wall takes about 70 rows.
"""
from __future__ import annotations

from typing import List, Optional, Sequence

import numpy as np

from .check import check_metric
from .fields import Constant, MetricFn

UNIT_TRIANGLE_AREA = np.sqrt(3.0) / 4.0


def _polygons_of(obj) -> List:
    """Shapely polygons from a Domain (``.regions``), a polygon, a multipolygon or a list."""
    regions = getattr(obj, "regions", obj)
    if hasattr(regions, "geoms"):  # MultiPolygon
        return list(regions.geoms)
    if hasattr(regions, "exterior"):
        return [regions]
    out: List = []
    for r in regions:
        out.extend(_polygons_of(r))
    return out


def _rings(poly) -> np.ndarray:
    """All ring edges of a polygon as an (E, 4) array x0, y0, x1, y1."""
    segs = []
    for ring in [poly.exterior] + list(poly.interiors):
        xy = np.asarray(ring.coords, dtype=float)[:, :2]
        segs.append(np.hstack([xy[:-1], xy[1:]]))
    return np.vstack(segs)


def _row_intervals(edges: np.ndarray, ys: np.ndarray):
    """Sorted crossing abscissae of each horizontal line ``y``: one row per line, padded
    with ``inf`` on the right to the largest crossing count."""
    x0, y0, x1, y1 = edges.T
    Y = ys[:, None]
    # half-open rule so that vertices are counted once
    cross = ((y0 <= Y) & (Y < y1)) | ((y1 <= Y) & (Y < y0))
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = x0 + (Y - y0) * (x1 - x0) / (y1 - y0)
    xc = np.where(cross, xc, np.inf)
    xc.sort(axis=1)
    width = int(cross.sum(axis=1).max()) if len(ys) else 0
    return xc[:, :width]


def _rows_integral(metric: MetricFn, edges: np.ndarray, ys: np.ndarray, heights: np.ndarray,
                   cells: np.ndarray) -> float:
    """Sum over rows ``ys`` of ``height * ∫ sqrt(det M) dx`` along each row."""
    xc = _row_intervals(edges, ys)
    if not xc.shape[1]:
        return 0.0
    # inside part of each row: union of intervals [xc[2k], xc[2k+1]]
    m = xc.shape[1] // 2
    starts, ends = xc[:, 0:2 * m:2], xc[:, 1:2 * m:2]
    valid = np.isfinite(starts) & np.isfinite(ends)
    starts = np.where(valid, starts, 0.0)
    ends = np.where(valid, ends, 0.0)
    step = max(1, CHUNK_ENTRIES // max(1, (len(cells) - 1) * m))
    return sum(_cells_integral(metric, starts[k:k + step], ends[k:k + step], ys[k:k + step],
                               heights[k:k + step], cells)
               for k in range(0, len(ys), step))


def _cells_integral(metric: MetricFn, starts: np.ndarray, ends: np.ndarray, ys: np.ndarray,
                    heights: np.ndarray, cells: np.ndarray) -> float:
    """Quadrature over the lattice cells of rows ``ys`` clipped to their inside intervals."""
    lo = np.maximum(cells[None, :-1, None], starts[:, None, :])  # (R, C, K)
    hi = np.minimum(cells[None, 1:, None], ends[:, None, :])
    seg = np.clip(hi - lo, 0.0, None)
    length = seg.sum(axis=2)
    r, c = np.nonzero(length > 0)
    if not len(r):
        return 0.0
    centre = (seg[r, c] * 0.5 * (lo[r, c] + hi[r, c])).sum(axis=1) / length[r, c]
    pts = np.column_stack([centre, ys[r]])
    M = check_metric(metric(pts), pts)
    density = np.sqrt(np.clip(M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0], 0.0, None))
    return float((density * length[r, c] * heights[r]).sum())


#: rows per chunk are chosen so that chunk arrays hold about this many entries (2 million
#: made the metric's temporaries on a chunk 380 MB on a graded boundary layer, the peak of
#: a whole meshing run; 200 thousand keeps them near 40 MB and was faster: 1.3 s, not 2.4 s)
CHUNK_ENTRIES = 200_000
#: growth rate (per unit length) of the spacing of the quadrature lines of a metric that has
#: no grid of its own, away from the sizes its probe found
LINE_RATE = 0.5


def _subdivided(lines: np.ndarray, level: float) -> np.ndarray:
    """``lines`` at ``level``: every ``1 / level``-th line (ends kept) for levels below 1,
    every interval cut into ``level`` equal parts above."""
    if level < 1:
        stride = int(round(1 / level))
        return np.unique(np.append(lines[::stride], lines[-1]))
    parts = np.arange(int(level)) / int(level)
    inner = lines[:-1, None] + np.diff(lines)[:, None] * parts[None, :]
    return np.append(inner.ravel(), lines[-1])


def _clipped(lines: np.ndarray, lo: float, hi: float, n: int) -> np.ndarray:
    """The lines inside ``(lo, hi)``, merged with ``n`` uniform intervals over it, ends included."""
    inside = lines[(lines > lo) & (lines < hi)]
    return np.unique(np.concatenate([np.linspace(lo, hi, n + 1), inside]))


def _polygon_integral(metric: MetricFn, poly, xs: np.ndarray, ys: np.ndarray) -> float:
    """``∫ sqrt(det M) dA`` over ``poly``: cells between the lines ``xs``, rows between ``ys``."""
    centres, heights = 0.5 * (ys[1:] + ys[:-1]), np.diff(ys)
    edges = _rings(poly)
    step = max(1, CHUNK_ENTRIES // len(edges))
    return sum(_rows_integral(metric, edges, centres[k:k + step], heights[k:k + step], xs)
               for k in range(0, len(centres), step))


def quadrature_lines(metric: MetricFn, box) -> tuple:
    """Lines ``(xs, ys)`` over ``box`` that follow the metric's sizes: a graded metric's own
    grid lines (its field is smooth between them), else lines one probed size apart along
    each axis, the spacing let grow at ``LINE_RATE`` (:func:`~anisomesh.metric.lines.graded_lines`)."""
    xs, ys = getattr(metric, "xs", None), getattr(metric, "ys", None)
    if xs is not None and ys is not None:
        return np.asarray(xs, float), np.asarray(ys, float)
    from .gradation import SAMPLE_SIDE, _axis_spacings, _lattice
    from .lines import graded_lines
    xmin, ymin, xmax, ymax = box
    px, py, probe = _lattice(xmin, ymin, xmax, ymax, SAMPLE_SIDE, SAMPLE_SIDE)
    sx, sy = _axis_spacings(check_metric(metric(probe), probe), SAMPLE_SIDE)
    return (graded_lines(px, sx, LINE_RATE, 1.0, MAX_LINES), graded_lines(py, sy, LINE_RATE, 1.0, MAX_LINES))


#: lines per axis of the first quadrature level (every other line of a finer set is skipped
#: until a level has about this many; the levels double from there)
START_LINES = 64
#: most quadrature lines per axis and polygon (a level's lines beyond it are not tried)
MAX_LINES = 4096


def metric_area(metric: MetricFn, polygons: Sequence, level: float, n: int = 16, lines=None) -> float:
    """``∫ sqrt(det M) dA`` over ``polygons`` at subdivision ``level`` of the quadrature lines
    (``lines`` = ``(xs, ys)``, by default :func:`quadrature_lines` over the polygons' bounds,
    merged with ``n`` uniform intervals across each polygon's box)."""
    polygons = [p for p in polygons if p.bounds[2] > p.bounds[0] and p.bounds[3] > p.bounds[1]]
    if not polygons:
        return 0.0
    if lines is None:
        b = np.array([p.bounds for p in polygons])
        lines = quadrature_lines(metric, (b[:, 0].min(), b[:, 1].min(), b[:, 2].max(), b[:, 3].max()))
    total = 0.0
    for poly in polygons:
        xmin, ymin, xmax, ymax = poly.bounds
        xs = _subdivided(_clipped(lines[0], xmin, xmax, n), level)
        ys = _subdivided(_clipped(lines[1], ymin, ymax, n), level)
        total += _polygon_integral(metric, poly, xs, ys)
    return total


def expected_count(metric: MetricFn, domain_or_polygons, n: int = 16, rtol: float = 0.02,
                   max_n: int = MAX_LINES) -> float:
    """Number of unit triangles ``metric`` asks for over the domain's regions.

    ``domain_or_polygons``: a Domain (its ``.regions``), a shapely (Multi)Polygon or an
    iterable of them.  The quadrature follows the metric (:func:`quadrature_lines`, merged
    with ``n`` uniform intervals per polygon), from about ``START_LINES`` of them per axis;
    the lines double until two levels agree within ``rtol``, or until a level would pass
    ``max_n`` lines per axis (then the finest value is returned).  A :class:`Constant`
    metric needs no quadrature: ``sqrt(det M)`` times the polygons' area (the limit the lines
    converge to; the quadrature levels took 0.04-0.1 s, a tenth of meshing a 2.7k-triangle
    domain).
    """
    polys = _polygons_of(domain_or_polygons)
    valid = [p for p in polys if p.bounds[2] > p.bounds[0] and p.bounds[3] > p.bounds[1]]
    if not valid:
        return 0.0
    if isinstance(metric, Constant):
        return float(np.sqrt(np.linalg.det(metric.tensor)) * sum(p.area for p in valid)) / UNIT_TRIANGLE_AREA
    b = np.array([p.bounds for p in valid])
    lines = quadrature_lines(metric, (b[:, 0].min(), b[:, 1].min(), b[:, 2].max(), b[:, 3].max()))
    widest = max(len(lines[0]), len(lines[1])) + n
    level = 1.0
    while level * widest > 2 * START_LINES:   # start from about START_LINES lines per axis
        level /= 2
    prev = metric_area(metric, valid, level, n, lines)
    while 2 * level * widest <= max(max_n, 2 * widest):
        level *= 2
        cur = metric_area(metric, valid, level, n, lines)
        if abs(cur - prev) <= rtol * max(abs(cur), 1e-300):
            prev = cur
            break
        prev = cur
    return prev / UNIT_TRIANGLE_AREA


def count_lower_bound(metric: MetricFn, domain, h_min: Optional[float] = None) -> float:
    """Unit triangles ``metric`` asks for over ``domain`` at least (sizes raised to
    ``h_min``), from the parts of it that bound their own area (``area_lower_bound``, e.g.
    :meth:`~anisomesh.metric.BoundaryLayer.area_lower_bound`); 0 when none does.

    An intersection is finer than each of its parts (``sqrt(det)`` of the intersection is
    at least each part's), so its bound is its parts' largest; a graded metric is finer
    than the metric it grades.  The bound needs no quadrature: it sees a layer far thinner
    than any quadrature line spacing, in milliseconds.
    """
    parts = getattr(metric, "metrics", None)
    if parts is not None:
        return max((count_lower_bound(m, domain, h_min) for m in parts), default=0.0)
    raw = getattr(metric, "raw", None)
    if raw is not None and raw is not metric:
        return count_lower_bound(raw, domain, h_min)
    bound = getattr(metric, "area_lower_bound", None)
    return float(bound(domain, h_min)) / UNIT_TRIANGLE_AREA if bound is not None else 0.0
