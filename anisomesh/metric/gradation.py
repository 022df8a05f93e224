"""Gradation control: bound how fast a metric's sizes may grow (Borouchaki-Hecht-Frey).

A metric ``M_j`` known at ``x_j`` constrains the metric at ``x_i`` to be at least

    grow(M_j, v) = M_j / (1 + ln(beta) * d)^2,   v = x_i - x_j,   d = sqrt(v^T M_j v),

i.e. every size of ``M_j`` may grow linearly with the physical distance, by the factor
``1 + ln(beta) * d`` after ``d`` units of metric length.  This is the standard "h-shock"
form used by MMG (``hgrad``) and BAMG: its growth rate is exactly ``ln(beta)`` per unit of
metric length (so sizes grow by about a factor ``beta`` per mesh edge), and it composes
exactly along a chain of points, so propagating it between grid neighbours reproduces the
direct bound.  The graded metric is ``M_i ∩ grow(M_j, x_i - x_j)`` over all ``j``
(intersection by simultaneous reduction: the smaller size wins), which is never coarser
than the input at the grid nodes.

Where the metric turns (a curved shock whose radius of curvature is comparable to the
tangential size) the intersection of rotated thin ellipses also shrinks sizes below the
input's smallest size: on the ``shock`` example (beta 1.5) the expected count grows from
about 590 to 1280 (smallest size 0.005 -> 0.0032).  ``keep_directions=True`` uses instead
the direction-preserving reduction of Alauzet ("Size gradation control of anisotropic
meshes", 2010): the eigenvectors of ``M_i`` are kept and each of its eigenvalues is raised
to the grown metric's value along that eigenvector (shock: about 640, smallest size
unchanged); the growth bound then holds along the principal directions only, and the sweeps
converge slowly (they usually stop at ``max_passes``).

Computation: the input metric is sampled on a ``SAMPLE_SIDE`` x ``SAMPLE_SIDE`` probe over
``bounds``; each probe column asks for an x spacing of one metric unit along x
(``min 1 / sqrt(M_xx)`` over the column), each probe row for a y spacing (``1 / sqrt(M_yy)``).
The grid lines follow these spacings, let grow at the gradation rate ``ln beta`` away from
the fine ones (:func:`~anisomesh.metric.lines.graded_lines`): a rectilinear grid whose lines
are dense only across the fine parts of the field, so its size follows the sizes asked for,
not the bounding box over the finest size (a 1e-7 layer along a wall of the unit square:
82 x 22 nodes instead of the 1 M-node cap; ``shock``: 125 x 83 instead of 201 x 201).  A thin
layer oblique to both axes still needs fine lines in both (its box over its thickness).
The constraint is propagated between the 8 grid neighbours by directional sweeps (for each
of the 8 neighbour offsets, one sweep through the grid in that direction, a whole
column/row at a time, vectorised), repeated until a pass changes no node (at most
``max_passes``).  A line is relaxed again only when the line it is relaxed from has changed
since (see ``_Sweeps``), so a pass after the first costs about as much as the changes it
makes.  ``max_nodes`` (default 1 M) caps the grid: beyond it every line spacing is widened
by the same factor (``coarsened``), and between nodes the field can then be coarser than the
input.  The metric's own ``h_min`` estimate is not used for the grid (it has no direction).

What is guaranteed (``keep_directions=False``, converged): along every edge of the 8-neighbour
grid, both ways, ``grow(M_j, x_i - x_j) <= (1 + CHANGE_RTOL) M_i``; hence the smallest size is
``ln beta``-Lipschitz along grid paths (``h_min(x_i) <= h_min(x_j) + ln(beta) * path length``).
Between nodes the graded tensors are interpolated bilinearly in log-Euclidean space
(``exp`` of interpolated ``log M``), which keeps the field as smooth as the grid made it;
``tests/test_gradation.py`` measures what holds between random points (the smallest size
Lipschitz within 10 %, the full bound within 1.3x in squared length for points half a metric
unit apart).  Intersecting the result with the raw metric at the query point as well (tried)
brought back the raw metric's sharp minima between nodes and broke the gradation bound
(shock: up to 3x per unit length), so the graded field is never coarser than the input at
the grid nodes and, between them, only within the half-cell interpolation.  Points outside
``bounds`` are clamped onto it.
"""
from __future__ import annotations

import time
from typing import Sequence, Tuple, Union

import numpy as np

from ..errors import MetricError
from .check import check_metric
from .lines import graded_lines, lines_needed
from .fields import Metric, MetricFn, as_metric
from .tensors import eig_abc, intersect_abc, join, spectral_abc, split

#: side of the sampling lattice used to find the metric's smallest size
SAMPLE_SIDE = 200
#: anisotropy-weighted turn between neighbouring probes, ``(ratio - 1) |sin(angle change)|``,
#: above which the lines are as dense as the finest size in both directions
TURNING = 0.2
#: grid lines per spacing asked for (2 was measured on the uniform grid: 2.3-2.8x slower on
#: shock and boundary_layer_hole, expected counts 1-4% higher, meshes of the same quality)
GRID_REFINE = 1.0
#: a node is updated when grow(B) exceeds A by more than a factor 1 + CHANGE_RTOL in some
#: direction (squared metric length; 0.015 % in length).  Against 1e-6, 1e-3 made 1.3-1.7x
#: fewer line relaxations (shock, boundary_layer_hole, tanh front: at 1e-6 the last one
#: stopped at ``max_passes`` unconverged) for the same expected counts within 0.1 %.  Each of
#: 1e-6, 1e-4 and 1e-3 gave one test mesh that fails ``curves.encroached`` (the engine's
#: sampled encroachment test, issue 13: test_engine's front, the README example); 3e-4 none
CHANGE_RTOL = 3e-4

Bounds = Union[Sequence[float], object]


def _bounds_of(bounds: Bounds) -> tuple:
    box = getattr(bounds, "bbox", bounds)
    try:
        xmin, ymin, xmax, ymax = (float(v) for v in box)
    except (TypeError, ValueError):
        raise MetricError(f"graded: bounds must be (xmin, ymin, xmax, ymax) or have .bbox, got {box!r}") from None
    if not (np.isfinite([xmin, ymin, xmax, ymax]).all() and xmax > xmin and ymax > ymin):
        raise MetricError(f"graded: empty or invalid bounds {box!r}")
    return xmin, ymin, xmax, ymax


def _lattice(xmin, ymin, xmax, ymax, nx, ny):
    xs, ys = np.linspace(xmin, xmax, nx), np.linspace(ymin, ymax, ny)
    X, Y = np.meshgrid(xs, ys)  # (ny, nx): row = y index, column = x index
    return xs, ys, np.column_stack([X.ravel(), Y.ravel()])


def _grown(sa, sb, sc, vx, vy, log_beta):
    """``grow(source, v) = source / (1 + ln(beta) |v|_source)^2`` for sources ``(sa, sb, sc)``
    (arrays of any common shape) and the vector ``v = (vx, vy)`` (``vx`` a number, ``vy`` a
    number or an array of the sources' shape).  Along the axes (row and column sweeps)
    ``|v|_S`` takes a single ``sqrt``; the temporaries are updated in place (this and
    :func:`_changes` are the hot loop: numpy's per-call overhead dominates)."""
    if np.isscalar(vy) and vy == 0.0:
        d = np.sqrt(sa)
        d *= log_beta * abs(vx)
    elif vx == 0.0:
        d = np.sqrt(sc)
        d *= log_beta * np.abs(vy)
    else:
        d = sa * (vx * vx)
        d += sb * (2.0 * vx * vy)
        d += sc * (vy * vy)
        np.sqrt(d, out=d)
        d *= log_beta
    d += 1.0
    d *= d
    s = np.reciprocal(d, out=d)
    return sa * s, sb * s, sc * s


def _changes(a, b, c, ga, gb, gc):
    """Mask of the targets ``(a, b, c)`` that intersecting with the grown metrics
    ``(ga, gb, gc)`` changes (beyond ``CHANGE_RTOL``)."""
    # a change iff the grown metric exceeds the target by more than a factor 1 + CHANGE_RTOL
    # in some direction (in squared metric length; affine-invariant, so as strict along
    # the small eigenvalue of a very anisotropic target as along the large one), i.e. iff
    # D = (1 + CHANGE_RTOL) target - grown is not positive semidefinite: a diagonal entry
    # or det(D) is negative
    f = 1.0 + CHANGE_RTOL
    da, dc, db = a * f, c * f, b * f
    da -= ga
    dc -= gc
    db -= gb
    change = np.minimum(da, dc) < 0.0
    da *= dc
    db *= db
    change |= da < db
    return change


def _keep_directions(a, b, c, ga, gb, gc):
    """Direction-preserving reduction (Alauzet 2010): keep the eigenvectors of the target
    ``(a, b, c)`` and raise each eigenvalue to the grown metric's value along that
    eigenvector.  Returns the mask of the entries that change and the eigenvalues raised
    (``l1``, ``l2``) with the cosine and sine of the first one's eigenvector, from which
    :func:`_rebuild` makes the result."""
    lmax, lmin, th = eig_abc(a, b, c)
    co, si = np.cos(th), np.sin(th)
    q1 = ga * co * co + 2.0 * gb * co * si + gc * si * si
    q2 = ga * si * si - 2.0 * gb * co * si + gc * co * co
    change = (q1 > lmax * (1.0 + CHANGE_RTOL)) | (q2 > lmin * (1.0 + CHANGE_RTOL))
    return change, (np.maximum(lmax, q1), np.maximum(lmin, q2), co, si)


def _rebuild(l1, l2, co, si):
    """The tensor with eigenvalues ``l1``, ``l2`` along ``(co, si)`` and ``(-si, co)``."""
    return l1 * co * co + l2 * si * si, (l1 - l2) * co * si, l1 * si * si + l2 * co * co


def _relax(a, b, c, sa, sb, sc, vx, vy, log_beta, keep_directions):
    """Bound the target line ``(a, b, c)`` by ``grow(source, v)``, in place; returns the
    indices that change, or None.  The new values are computed on those indices only."""
    ga, gb, gc = _grown(sa, sb, sc, vx, vy, log_beta)
    if keep_directions:
        change, parts = _keep_directions(a, b, c, ga, gb, gc)
    else:
        change = _changes(a, b, c, ga, gb, gc)
    if not change.any():
        return None
    idx = np.flatnonzero(change)
    if keep_directions:
        a[idx], b[idx], c[idx] = _rebuild(*(p[idx] for p in parts))
    else:
        a[idx], b[idx], c[idx] = intersect_abc(a[idx], b[idx], c[idx], ga[idx], gb[idx], gc[idx])
    return idx


# the 8 neighbour offsets (di, dj) = (row step, column step) of the source relative to target
_OFFSETS = ((0, -1), (0, 1), (-1, 0), (1, 0), (-1, -1), (-1, 1), (1, -1), (1, 1))


class _Sweeps:
    """The grid tensors being graded, and the directional sweeps over them.

    Layout: the components are kept twice, as ``rows`` (three ``(ny, nx)`` arrays) and as
    ``cols`` (their contiguous transposes), so that every sweep reads contiguous lines (a
    strided column made the column sweeps 2.5x slower than the row sweeps on a 1001 x 1001
    grid); each update is written to both.

    Skipping: relaxing line ``k`` from the neighbouring line cannot change it again while
    that source line is unchanged, since targets only get finer (the intersection and the
    direction-preserving reduction are monotone, and the change tolerance grows with the
    target).  Every line relaxation gets a tick of
    ``clock``; ``modified[layout][line]`` is the last tick that changed a node of the line
    (an update of a row at columns ``idx`` stamps those columns too, and vice versa) and
    ``done[offset][line]`` the last tick at which that offset relaxed the line.  A line is
    relaxed only when its source was modified after that, so a pass that only confirms
    convergence costs next to nothing."""

    def __init__(self, A, B, C, xs, ys, log_beta, keep_directions):
        self.rows = (A, B, C)
        self.cols = tuple(np.ascontiguousarray(X.T) for X in self.rows)
        self.xs, self.ys = np.asarray(xs, float), np.asarray(ys, float)
        self.log_beta = log_beta
        self.keep_directions = keep_directions
        ny, nx = A.shape
        self.clock = 0
        self.modified = {"rows": np.zeros(ny, np.int64), "cols": np.zeros(nx, np.int64)}
        self.done = {(di, dj): np.full(nx if dj else ny, -1, np.int64) for di, dj in _OFFSETS}

    def sweep(self, di, dj) -> int:
        """One sweep propagating from the neighbour at offset (di, dj); returns the number of
        lines updated.  Sweeps go along columns when ``dj != 0`` (each step a whole column),
        along rows otherwise, in the direction away from the source."""
        if dj != 0:   # lines are columns; along them, the source is shifted by di
            lines, other, mine, cross, step, shift = self.cols, self.rows, "cols", "rows", dj, di
        else:
            lines, other, mine, cross, step, shift = self.rows, self.cols, "rows", "cols", di, 0
        modified, crossed, done = self.modified[mine], self.modified[cross], self.done[(di, dj)]
        n_lines, n = lines[0].shape
        tgt = slice(max(0, -shift), n - max(0, shift))
        src = slice(max(0, shift), n - max(0, -shift))
        # x_i - x_j: across the lines one spacing per line pair, along them one per node
        across = self.xs if dj != 0 else self.ys
        along = self.ys[tgt] - self.ys[src] if shift else 0.0
        order = range(1, n_lines) if step < 0 else range(n_lines - 2, -1, -1)
        changed = 0
        for k in order:
            if modified[k + step] < done[k]:
                continue
            self.clock += 1
            done[k] = self.clock
            gap = across[k] - across[k + step]
            vx, vy = (gap, along) if dj != 0 else (0.0, gap)
            idx = _relax(*(X[k, tgt] for X in lines), *(X[k + step, src] for X in lines),
                         vx, vy, self.log_beta, self.keep_directions)
            if idx is None:
                continue
            changed += 1
            modified[k] = crossed[idx + tgt.start] = self.clock
            for X, Y in zip(lines, other):
                Y[tgt, k] = X[k, tgt]
        return changed


def _turning(a: np.ndarray, b: np.ndarray, c: np.ndarray, axis: int) -> np.ndarray:
    """Whether each probe tensor's direction turns, against a neighbour along ``axis`` of the
    probe lattice, by much relative to its anisotropy: ``(ratio - 1) |sin(angle change)|``
    above ``TURNING`` (an isotropic tensor has no direction to turn)."""
    lam_max, lam_min, theta = eig_abc(a, b, c)
    ratio = np.sqrt(lam_max / lam_min)
    turn = np.abs(np.sin(np.diff(theta, axis=axis)))
    weight = np.minimum(np.delete(ratio, 0, axis=axis), np.delete(ratio, -1, axis=axis)) - 1.0
    step = weight * turn > TURNING
    out = np.zeros(a.shape, bool)
    lo = [slice(None)] * 2
    hi = [slice(None)] * 2
    lo[axis], hi[axis] = slice(None, -1), slice(1, None)
    out[tuple(lo)] |= step
    out[tuple(hi)] |= step
    return out


def _axis_spacings(M: np.ndarray, side: int) -> Tuple[np.ndarray, np.ndarray]:
    """Spacings the probe tensors ``M`` (``side * side`` of them, rows along x) ask for along
    x at each probe column and along y at each probe row: the smallest over the column
    (row) of one metric unit along the axis, ``1 / sqrt(M_xx)`` (``1 / sqrt(M_yy)``), or of
    the smallest size ``1 / sqrt(lam_max)`` where the tensors turn along that axis.

    Long steps between thin tensors of different directions make their intersections
    needlessly fine (``boundary_layer_hole``: cells as long as 0.05 along the circle made the
    expected count 8 % higher than the uniform grid's 0.01), so where the field turns the
    lines are as dense as its finest size; a layer along a straight wall does not turn, and
    keeps lines one tangential size apart along it."""
    a, b, c = (x.reshape(side, side) for x in split(M))
    finest = eig_abc(a, b, c)[0]
    along_x = np.where(_turning(a, b, c, axis=1), finest, a)
    along_y = np.where(_turning(a, b, c, axis=0), finest, c)
    return 1.0 / np.sqrt(along_x.max(axis=0)), 1.0 / np.sqrt(along_y.max(axis=1))


class Graded(Metric):
    """See :func:`graded`.  Attributes: ``xs``, ``ys`` (the grid lines), ``shape`` (ny, nx)
    of the grid, ``passes`` run, ``coarsened`` (the factor by which ``max_nodes`` widened the
    lines; 1 when it did not), ``seconds`` spent, ``h_min``/``h_max`` of the graded grid."""

    def __init__(self, metric: MetricFn, beta: float, bounds: Bounds,
                 max_nodes: int = 1_000_000, max_passes: int = 10, keep_directions: bool = False):
        beta = float(beta)
        if not (np.isfinite(beta) and beta >= 1.0):
            raise MetricError(f"graded: beta must be >= 1, got {beta}")
        start = time.perf_counter()
        self.raw = as_metric(metric)
        self.beta = beta
        self.keep_directions = bool(keep_directions)
        self.bounds = _bounds_of(bounds)
        xmin, ymin, xmax, ymax = self.bounds
        log_beta = np.log(beta)
        # the spacings asked for along each axis, by sampling
        px, py, probe = _lattice(xmin, ymin, xmax, ymax, SAMPLE_SIDE, SAMPLE_SIDE)
        sx, sy = _axis_spacings(check_metric(self.raw(probe), probe), SAMPLE_SIDE)
        budget = max(4, int(max_nodes))
        need = (lines_needed(px, sx, log_beta) / GRID_REFINE + 2) * (lines_needed(py, sy, log_beta) / GRID_REFINE + 2)
        self.coarsened = max(1.0, np.sqrt(need / budget))
        refine = GRID_REFINE * self.coarsened
        self.xs = graded_lines(px, sx, log_beta, refine, budget // 2)
        self.ys = graded_lines(py, sy, log_beta, refine, budget // len(self.xs))
        X, Y = np.meshgrid(self.xs, self.ys)  # (ny, nx): row = y index, column = x index
        nodes = np.column_stack([X.ravel(), Y.ravel()])
        ny, nx = self.shape = (len(self.ys), len(self.xs))
        A, B, C = (v.reshape(ny, nx).copy() for v in split(check_metric(self.raw(nodes), nodes)))
        sweeps = _Sweeps(A, B, C, self.xs, self.ys, log_beta, self.keep_directions)
        self.passes = 0
        for _ in range(max_passes):
            self.passes += 1
            if not sum(sweeps.sweep(di, dj) for di, dj in _OFFSETS):
                break
        self._log = la, lb, lc = spectral_abc(A, B, C, np.log)
        # the eigenvalues of log M are the logs of M's (cheaper than eig_abc on the grid)
        mid, rad = 0.5 * (la + lc), np.hypot(0.5 * (la - lc), lb)
        self.h_min = float(np.exp(-0.5 * (mid + rad).max()))
        if self.raw.h_min is not None:
            self.h_min = min(self.h_min, float(self.raw.h_min))
        self.h_max = float(np.exp(-0.5 * (mid - rad).min()))
        self.seconds = time.perf_counter() - start

    def grid_tensors(self) -> np.ndarray:
        """The graded tensors at the grid nodes, shape ``(ny, nx, 2, 2)``."""
        return join(*spectral_abc(*self._log, np.exp))

    def _eval(self, pts: np.ndarray) -> np.ndarray:
        xs, ys = self.xs, self.ys
        x = np.clip(pts[:, 0], xs[0], xs[-1])
        y = np.clip(pts[:, 1], ys[0], ys[-1])
        j = np.clip(np.searchsorted(xs, x, side="right") - 1, 0, len(xs) - 2)
        i = np.clip(np.searchsorted(ys, y, side="right") - 1, 0, len(ys) - 2)
        u = (x - xs[j]) / (xs[j + 1] - xs[j])
        v = (y - ys[i]) / (ys[i + 1] - ys[i])
        w00, w01, w10, w11 = (1 - u) * (1 - v), u * (1 - v), (1 - u) * v, u * v
        comps = [L[i, j] * w00 + L[i, j + 1] * w01 + L[i + 1, j] * w10 + L[i + 1, j + 1] * w11
                 for L in self._log]
        ga, gb, gc = spectral_abc(*comps, np.exp)
        return join(ga, gb, gc)

    def describe(self) -> str:
        ny, nx = self.shape
        return f"graded(beta={self.beta:g}, grid {nx}x{ny}, {self.passes} passes) of {self.raw.describe()}"


def graded(metric: MetricFn, beta: float, bounds: Bounds, max_nodes: int = 1_000_000,
           max_passes: int = 10, keep_directions: bool = False) -> Graded:
    """``metric`` with its gradation bounded: sizes grow by at most ``1 + ln(beta)`` per unit
    of metric length (rate ``ln beta``; see the module docstring), on ``bounds`` =
    ``(xmin, ymin, xmax, ymax)`` or an object with ``.bbox`` (e.g. a Domain).

    ``beta`` >= 1 (1.3 in MMG and anisomesh's default, `anisomesh.defaults.DEFAULT_GRADATION`); ``max_nodes`` caps the
    background grid, ``max_passes`` the sweeps.  Never coarser than ``metric`` at the grid nodes.
    ``keep_directions`` switches from the full intersection to the direction-preserving
    reduction (see the module docstring): less refinement where the metric turns, but the
    growth bound then holds only along the principal directions.
    """
    return Graded(metric, beta, bounds, max_nodes=max_nodes, max_passes=max_passes,
                  keep_directions=keep_directions)
