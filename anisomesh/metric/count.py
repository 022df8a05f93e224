"""Expected triangle count of a metric over a domain: ``∫ sqrt(det M) dA / (sqrt(3)/4)``.

A unit equilateral triangle in the metric has area ``sqrt(3)/4`` in metric space, and an
area element ``dA`` has metric area ``sqrt(det M) dA``; so the integral is the number of
unit triangles the metric asks for.

Quadrature: per polygon, horizontal lines at the centres of ``n_y`` rows cut the polygon
into intervals (exact even-odd crossings of the rings); each row is split into cells of a
regular lattice, and each cell contributes ``f(centre of its inside part) * inside length *
row height``.  The lattice is refined (doubling both directions) until two successive
levels agree within ``rtol`` (2 %), starting from ``n`` cells across the longest side.
"""
from __future__ import annotations

from typing import List, Sequence

import numpy as np

from .check import check_metric
from .fields import MetricFn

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


def _rows_integral(metric: MetricFn, edges: np.ndarray, ys: np.ndarray, cells: np.ndarray) -> float:
    """Sum over rows ``ys`` of ``∫ sqrt(det M) dx`` along each row (unit row height)."""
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
    return sum(_cells_integral(metric, starts[k:k + step], ends[k:k + step], ys[k:k + step], cells)
               for k in range(0, len(ys), step))


def _cells_integral(metric: MetricFn, starts: np.ndarray, ends: np.ndarray, ys: np.ndarray,
                    cells: np.ndarray) -> float:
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
    return float((density * length[r, c]).sum())


#: rows per chunk are chosen so that chunk arrays hold about this many entries (2 million
#: made the metric's temporaries on a chunk 380 MB on a graded boundary layer, the peak of
#: a whole meshing run; 200 thousand keeps them near 40 MB and was faster: 1.3 s, not 2.4 s)
CHUNK_ENTRIES = 200_000


def _polygon_integral(metric: MetricFn, poly, nx: int, ny: int) -> float:
    xmin, ymin, xmax, ymax = poly.bounds
    hy = (ymax - ymin) / ny
    ys = ymin + (np.arange(ny) + 0.5) * hy
    edges = _rings(poly)
    cells = np.linspace(xmin, xmax, nx + 1)
    step = max(1, CHUNK_ENTRIES // len(edges))
    total = sum(_rows_integral(metric, edges, ys[k:k + step], cells) for k in range(0, ny, step))
    return total * hy


def metric_area(metric: MetricFn, polygons: Sequence, level: int) -> float:
    """``∫ sqrt(det M) dA`` over ``polygons`` on lattice ``level`` (cells ``level`` across
    the longest side of each polygon's bounding box)."""
    total = 0.0
    for poly in polygons:
        xmin, ymin, xmax, ymax = poly.bounds
        w, h = xmax - xmin, ymax - ymin
        if w <= 0 or h <= 0:
            continue
        side = max(w, h)
        total += _polygon_integral(metric, poly, max(1, int(np.ceil(level * w / side))),
                                   max(1, int(np.ceil(level * h / side))))
    return total


def expected_count(metric: MetricFn, domain_or_polygons, n: int = 64, rtol: float = 0.02,
                   max_n: int = 2048) -> float:
    """Number of unit triangles ``metric`` asks for over the domain's regions.

    ``domain_or_polygons``: a Domain (its ``.regions``), a shapely (Multi)Polygon or an
    iterable of them.  Starts with ``n`` cells across each polygon and doubles until two
    levels agree within ``rtol``, or ``max_n`` is reached (then the finest value is returned).
    """
    polys = _polygons_of(domain_or_polygons)
    level = max(4, int(n))
    prev = metric_area(metric, polys, level)
    while level < max_n:
        level *= 2
        cur = metric_area(metric, polys, level)
        if abs(cur - prev) <= rtol * max(abs(cur), 1e-300):
            prev = cur
            break
        prev = cur
    return prev / UNIT_TRIANGLE_AREA
