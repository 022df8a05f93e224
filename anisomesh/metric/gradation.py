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
converge slowly (``shock``: 25 passes).

Computation: the input metric is sampled on a ``SAMPLE_SIDE`` x ``SAMPLE_SIDE`` probe over
``bounds``; each probe column asks for an x spacing of one metric unit along x
(``min 1 / sqrt(M_xx)`` over the column), each probe row for a y spacing (``1 / sqrt(M_yy)``).
The grid lines follow these spacings, let grow at the gradation rate ``ln beta`` away from
the fine ones (:func:`~anisomesh.metric.lines.graded_lines`): a rectilinear grid whose lines
are dense only across the fine parts of the field, so its size follows the sizes asked for,
not the bounding box over the finest size (a 1e-7 layer along a wall of the unit square:
82 x 22 nodes instead of the 1 M-node cap; ``shock``: 174 x 83 instead of 201 x 201).  A thin
layer oblique to both axes still needs fine lines in both (its box over its thickness).
The constraint is propagated between the 8 grid neighbours by directional Gauss-Seidel
sweeps: for each of the 8 neighbour offsets, one sweep through the grid away from that
neighbour, a whole column or row at a time (vectorised along it), repeated until a pass
changes no node (at most ``max_passes``, default ``MAX_PASSES``; ``converged`` tells which).
A line is relaxed again only when the line it is relaxed from has changed since (see
``_Sweeps``), so a pass after the first costs about as much as the changes it makes.  With
numba installed (optional) a pass runs as one compiled loop over the nodes
(``metric.sweep_compiled``, same result bit for bit; on large grids, see
``COMPILED_MIN_LINES``): the tanh front's grading takes 0.12 s CPU instead of 0.68 s.  In
numpy the cost is the number of numpy calls (lines x passes x 8 x about 40), not the arithmetic, so the
relaxation of a line is written for few calls: the tensors stacked ``(3, lines, n)`` with a
zero tensor padding each line's ends (a diagonal's source beyond the edge; ``grow(0) = 0``
asks nothing), the target line updated in place through a view, and the intersection in the
closed form of :func:`_intersect_where` (the generalised eigenvalues of the pencil, no
eigenvectors; the same result as :func:`~anisomesh.metric.tensors.intersect_abc` within
rounding).  A diagonal sweep gives the same result through the columns or the rows; through
the rows, the two diagonals from the same neighbouring row, adjacent in the order, run
pipelined in one batch (exactly as one after the other), which pays unless the grid has
many more rows than columns (:func:`_schedule`).  The order of the sweeps matters: the intersection of thin rotated
tensors is not associative, so another order reaches another fixed point that satisfies the
same bound (measured on ``shock``: all column sweeps first +28 % expected count, all row
sweeps first -6 %; an active-set Jacobi wavefront, all changed nodes' neighbours relaxed at
once, took 175 iterations and made the nodes' sum of ``sqrt(det M)`` 2.1x); the order is the
one the counts and meshes were tuned with.  ``max_nodes`` (default 1 M) caps the grid: beyond it
every line spacing is widened by the same factor (``coarsened``), and between nodes the field
can then be coarser than the input.  The metric's own ``h_min`` estimate is not used for the
grid (it has no direction).

What is guaranteed (``keep_directions=False``, ``converged``): along every edge of the 8-neighbour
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
from typing import Optional, Sequence, Tuple, Union

import numpy as np

from .. import accel
from ..errors import MetricError
from .check import check_metric
from .lines import graded_lines, lines_needed
from .fields import Metric, MetricFn, as_metric
from .pencil import diagonal_divisor, exceeds, intersection_weights, pencil, straight_divisor
from .sweep_compiled import compiled_pass
from .tensors import Abc, eig_abc, join, spectral_abc, split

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
#: grid lines (``nx + ny``) from which the sweeps are compiled (numba, when installed) even
#: if numba is not loaded yet.  Numba's start-up costs a process about 0.46 s CPU (import 0.32 s,
#: loading the cached kernel 0.14 s); the numpy sweeps 0.4-1.6 ms per grid line (CPU: atan
#: front 0.16 s for 416 lines, shock 0.17 s for 257, tanh front 0.68 s for 632, where the
#: compiled sweeps take 0.12 s): from about 600 lines compiling pays in a fresh process
COMPILED_MIN_LINES = 600
#: gradings this process ran with the numpy sweeps; from the second on, smaller grids are
#: compiled too: a process that grades again is meshing repeatedly (a FreeCAD session, a
#: script's loop, the benchmark's repetitions), and pays numba's start-up once for all of
#: them, while a one-shot run of a small sketch never pays it
_numpy_gradings = 0
#: cap on the sweep passes, far above what the bench cases take (2-10 passes; the
#: direction-keeping reduction 25 on ``shock``): a result stopped by it says so (``converged``)
MAX_PASSES = 50
#: lines of at least this many nodes test for changes first and intersect the changing nodes
#: only (:func:`_intersect_where`); shorter ones intersect every node (fewer numpy calls)
LONG_LINE = 512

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


def _grown(S: np.ndarray, length, across: int, along_sq=None, along_2=None) -> np.ndarray:
    """``grow(S, v) = S / (1 + ln(beta) |v|_S)^2`` for the source tensors ``S`` (components
    first, ``(3, h, n)``: ``h`` lines of ``n`` nodes) and ``v = x_target - x_source`` scaled by
    ``ln beta`` (see :class:`_Layout`): ``length`` (a number, or ``(h, 1)``) across the
    lines, whose direction is the
    axis of component ``S[across]`` (0: x, the lines are columns; 2: y, rows), and for a
    diagonal per node along them ``along_sq = v_along^2`` and ``along_2 = 2 v_along``.  This
    and :func:`_intersect_where` are the numpy path's hot loop (numpy's per-call overhead
    dominates); the algebra is ``metric.pencil``'s, shared with the compiled sweeps."""
    if along_sq is None:
        return S / straight_divisor(S[across], length)
    return S / diagonal_divisor(S[across], S[1], S[2 - across], length, along_sq, along_2)


def _intersect_where(T: np.ndarray, G: np.ndarray) -> Optional[np.ndarray]:
    """Intersect the targets ``T`` with the grown metrics ``G`` (both ``(3, ...)``) where ``G``
    exceeds ``T`` by more than a factor ``1 + CHANGE_RTOL`` in some direction (squared metric
    length; affine-invariant, so as strict along the small eigenvalue of a very anisotropic
    target as along the large one); ``T`` is updated in place, the mask of the changes returned
    (None when nothing changes).

    Short lines (numpy's per-call overhead dominates) take the closed form of
    :func:`~anisomesh.metric.pencil.pencil` on every node and keep it where it changes; lines
    of ``LONG_LINE`` nodes or more (the arithmetic dominates) are first tested by
    :func:`~anisomesh.metric.pencil.exceeds` (fewer operations) and take the closed form on
    the changing nodes only."""
    if T.shape[-1] < LONG_LINE:
        mu_p, det_g, root = pencil(*T, *G)
        if not mu_p.max() > 1.0 + CHANGE_RTOL:
            return None
        change = mu_p > 1.0 + CHANGE_RTOL
        c_g, c_t = intersection_weights(mu_p, det_g, root)
        np.copyto(T, c_g * G + c_t * T, where=change)
        return change
    change = exceeds(*T, *G, 1.0 + CHANGE_RTOL)
    if not change.any():
        return None
    at = (slice(None),) + np.nonzero(change)
    Tc, Gc = T[at], G[at]
    c_g, c_t = intersection_weights(*pencil(*Tc, *Gc))
    T[at] = c_g * Gc + c_t * Tc
    return change


def _keep_directions(T: np.ndarray, G: np.ndarray) -> Optional[np.ndarray]:
    """Direction-preserving reduction (Alauzet 2010) of ``T`` by ``G``, in place like
    :func:`_intersect_where`: keep the eigenvectors of the target and raise each eigenvalue
    to the grown metric's value along that eigenvector (where that exceeds it by more than
    ``CHANGE_RTOL``); returns the mask of the changes, or None."""
    lmax, lmin, th = eig_abc(*T)
    co, si = np.cos(th), np.sin(th)
    ga, gb, gc = G
    q1 = ga * co * co + 2.0 * gb * co * si + gc * si * si
    q2 = ga * si * si - 2.0 * gb * co * si + gc * co * co
    change = (q1 > lmax * (1.0 + CHANGE_RTOL)) | (q2 > lmin * (1.0 + CHANGE_RTOL))
    if not change.any():
        return None
    l1, l2 = np.maximum(lmax, q1), np.maximum(lmin, q2)
    np.copyto(T, np.stack([l1 * co * co + l2 * si * si, (l1 - l2) * co * si, l1 * si * si + l2 * co * co]),
              where=change)
    return change


# the 8 neighbour offsets (di, dj) = (row step, column step) of the source relative to the
# target, in the order of the sweeps of one pass
_OFFSETS = ((0, -1), (0, 1), (-1, 0), (1, 0), (-1, -1), (-1, 1), (1, -1), (1, 1))


def _schedule(nx: int, ny: int) -> Tuple[Tuple[Tuple[Tuple[int, int], ...], bool], ...]:
    """The sweeps of one pass in the order of ``_OFFSETS``, as ``(offsets, columns)``: one
    offset, or two run pipelined, and whether they go through the columns (each step a whole
    column) or the rows.  The straight offsets have no choice.  A diagonal sweep gives the
    same result either way (each node is relaxed once, after its source); through the rows
    the two diagonals from the row below (and the two from the row above), adjacent in the
    order, run pipelined (see ``_Sweeps``): ``ny`` steps for both, against ``nx - 1`` for each
    through the columns; a step of two costs about 1.2 steps of one (numpy calls, not the
    arithmetic, are the cost), hence the rows when ``ny < 1.6 nx``."""
    head = tuple(((off,), off[1] != 0) for off in _OFFSETS[:4])
    if ny < 1.6 * nx:
        return head + ((_OFFSETS[4:6], False), (_OFFSETS[6:8], False))
    return head + tuple(((off,), True) for off in _OFFSETS[4:])


class _Layout:
    """The grid tensors as lines of one direction: ``lines`` ``(3, n_lines, n + 2)`` (the
    components stacked; a zero tensor at both ends of every line), with per-offset tables for
    the offsets that sweep these lines: the source line's step (``-1`` or ``+1``), the shift
    of each node's source along the line (a diagonal's: the zero tensor beyond the grid's edge
    then asks nothing, ``grow(0) = 0``, so a line is relaxed whole, without per-offset
    slices), and ``x_target - x_source`` scaled by ``ln beta`` as :func:`_grown` takes it:
    ``length`` per target line, ``along_sq`` and ``along_2`` per node of a diagonal's line."""

    def __init__(self, lines: np.ndarray, across: np.ndarray, along: np.ndarray, offsets,
                 columns: bool, log_beta: float):
        self.lines = lines
        n_lines, n = lines.shape[1], lines.shape[2] - 2
        self.n_lines, self.n = n_lines, n
        self.offsets = tuple(offsets)
        self.index = {off: i for i, off in enumerate(offsets)}
        self.step = tuple(dj if columns else di for di, dj in offsets)
        self.shift = tuple(di if columns else dj for di, dj in offsets)
        self.length = np.zeros((len(offsets), n_lines))
        self.along_sq = np.zeros((len(offsets), 1, n))
        self.along_2 = np.zeros((len(offsets), 1, n))
        for i, (step, shift) in enumerate(zip(self.step, self.shift)):
            k = np.arange(max(0, -step), n_lines - max(0, step))
            gap = log_beta * (across[k] - across[k + step])
            p = np.arange(max(0, -shift), n - max(0, shift))
            v = log_beta * (along[p] - along[p + shift])
            self.length[i, k] = gap
            self.along_sq[i, 0, p], self.along_2[i, 0, p] = v * v, 2.0 * v
        self.across = 0 if columns else 2
        self.modified = np.zeros(n_lines, np.int64)
        #: per offset (in ``offsets`` order) and line, the tick at which it last relaxed it
        self.done = np.full((len(self.offsets), n_lines), -1, np.int64)

    def arrays(self) -> tuple:
        """The layout as the compiled pass takes it (``metric.sweep_compiled``)."""
        return (self.lines, self.modified, self.done, np.array(self.step, np.int64),
                np.array(self.shift, np.int64), self.length,
                np.ascontiguousarray(self.along_sq[:, 0]), np.ascontiguousarray(self.along_2[:, 0]))


class _Sweeps:
    """The grid tensors being graded, and the directional sweeps over them.

    Layout: the three components are stacked and kept twice, as rows (``(3, ny, nx + 2)``)
    and as columns (``(3, nx, ny + 2)``, the transpose), so that every sweep reads contiguous
    lines (a strided column made the column sweeps 2.5x slower than the row sweeps on a
    1001 x 1001 grid); each update is written to both (see :class:`_Layout`).

    A diagonal sweep goes through the columns, or through the rows pipelined with the other
    diagonal from the same row (:meth:`sweep_pair`; :func:`_schedule` chooses).

    Skipping: relaxing line ``k`` from the neighbouring line cannot change it again while
    that source line is unchanged, since targets only get finer (the intersection and the
    direction-preserving reduction are monotone, and the change tolerance grows with the
    target).  Every line relaxation (or pipelined pair) gets a tick of ``clock``; ``modified``
    of a layout's line is the last tick that changed a node of it (an update of a row at
    columns ``idx`` stamps those columns too, and vice versa) and ``done[offset, line]`` the
    last tick at which that offset relaxed the line.  A line is relaxed only when its source
    was modified at that tick or later (a pair's second sweep may change the row the first
    read in the same batch), so a pass that only confirms convergence costs next to nothing.

    Compiled: with numba installed, a pass is one call of ``metric.sweep_compiled`` on the
    same arrays, with the same result bit for bit (``compiled``: None chooses it from
    ``COMPILED_MIN_LINES`` grid lines, after a first grading in numpy in this process, or
    when numba is loaded already; True whenever numba is there, False never; the
    direction-keeping reduction is numpy only)."""

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, xs, ys, log_beta: float,
                 keep_directions: bool, compiled: Optional[bool] = None):
        ny, nx = A.shape
        xs, ys = np.asarray(xs, float), np.asarray(ys, float)
        rows = np.zeros((3, ny, nx + 2))
        rows[:, :, 1:-1] = (A, B, C)
        cols = np.zeros((3, nx, ny + 2))
        cols[:, :, 1:-1] = rows[:, :, 1:-1].transpose(0, 2, 1)
        self.schedule = _schedule(nx, ny)
        swept = {c: [off for offs, cc in self.schedule if cc == c for off in offs] for c in (False, True)}
        self.rows = _Layout(rows, ys, xs, swept[False], False, log_beta)
        self.cols = _Layout(cols, xs, ys, swept[True], True, log_beta)
        self.reduce = _keep_directions if keep_directions else _intersect_where
        self.clock = 0
        worth = len(xs) + len(ys) >= COMPILED_MIN_LINES or _numpy_gradings > 0 or accel.loaded()
        use = worth if compiled is None else compiled
        self.compiled = compiled_pass() if use and not keep_directions else None
        if self.compiled is not None:
            self._arrays = (self.rows.arrays(), self.cols.arrays(), np.array(
                [(int(c), (self.cols if c else self.rows).index[offs[0]],
                  (self.cols if c else self.rows).index[offs[1]] if len(offs) > 1 else -1)
                 for offs, c in self.schedule], np.int64))

    def tensors(self) -> Abc:
        """The components ``(A, B, C)`` of the grid tensors, ``(ny, nx)`` each (contiguous
        copies: the log and the interpolation afterwards run on them)."""
        return tuple(np.ascontiguousarray(X) for X in self.rows.lines[:, :, 1:-1])

    def start_from(self, changed: np.ndarray) -> None:
        """Let the first pass relax only from the lines through the nodes ``changed`` (flat,
        row-major): for tensors that were converged before those nodes were refined, no
        other line's source has changed, and a refined node cannot be changed by its own
        unchanged sources (the reduction is monotone).  Same result as sweeping every line,
        at the cost of the changes (``metric.turning`` re-grades after refining a few nodes:
        its first full pass relaxed all 94k-node tanh front lines for 7.8k changed nodes)."""
        rows, cols = np.divmod(np.asarray(changed, dtype=np.int64), self.cols.n_lines)
        for layout, lines in ((self.rows, rows), (self.cols, cols)):
            layout.modified[:] = -1
            layout.modified[np.unique(lines)] = 0
            layout.done[:] = 0

    def sweep_pass(self) -> int:
        """One pass: the sweeps from all 8 neighbours; returns the number of line relaxations
        that changed something (0: converged)."""
        if self.compiled is not None:
            rows, cols, schedule = self._arrays
            changed, self.clock = self.compiled(rows, cols, schedule, self.clock, CHANGE_RTOL, LONG_LINE)
            return changed
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            return sum(self.sweep(offs[0], columns) if len(offs) == 1 else self.sweep_pair(*offs)
                       for offs, columns in self.schedule)

    def sweep(self, off: Tuple[int, int], columns: bool) -> int:
        """The sweep propagating from the neighbour at ``off``, through the columns or the
        rows, in the direction away from the source; returns the number of lines changed."""
        mine = self.cols if columns else self.rows
        i = mine.index[off]
        done, step = mine.done[i], mine.step[i]
        changed = 0
        for k in (range(1, mine.n_lines) if step < 0 else range(mine.n_lines - 2, -1, -1)):
            if mine.modified[k + step] >= done[k]:
                changed += self._relax(mine, i, k)
        return changed

    def sweep_pair(self, first: Tuple[int, int], second: Tuple[int, int]) -> int:
        """The diagonal sweeps from ``first`` and ``second`` (from the same neighbouring row)
        through the rows, pipelined: ``second`` one row behind ``first``, i.e. on the row
        ``first`` reads, both rows relaxed in one batch on a view of the two.  The sources are
        copied before the batch writes, so ``first`` reads that row as ``second`` left it in
        the previous step, as it would with the sweeps run one after the other; returns the
        number of rows changed."""
        mine = self.rows
        i0, i1 = mine.index[first], mine.index[second]
        step, n, n_lines = mine.step[i0], mine.n, mine.n_lines
        # rows of the batch view: [second's, first's] upwards, [first's, second's] downwards
        order = (i1, i0) if step < 0 else (i0, i1)
        at0, at1 = order.index(i0), order.index(i1)
        along_sq, along_2 = mine.along_sq[list(order), 0], mine.along_2[list(order), 0]
        sources, length = np.empty((3, 2, n)), np.empty((2, 1))
        lines, done0, done1 = mine.lines, mine.done[i0], mine.done[i1]
        sh0, sh1 = mine.shift[i0], mine.shift[i1]
        changed = 0
        for s_ in range(n_lines):
            k0 = 1 + s_ if step < 0 else n_lines - 2 - s_
            k1 = k0 + step                       # second's target: the row first reads
            ok0, ok1 = 0 <= k0 < n_lines and 0 <= k0 + step < n_lines, s_ > 0
            need0 = ok0 and mine.modified[k0 + step] >= done0[k0]
            need1 = ok1 and mine.modified[k1 + step] >= done1[k1]
            if not (need0 or need1):
                continue
            if not (ok0 and ok1):   # the pipeline's ends: one row
                changed += self._relax(mine, i0, k0) if ok0 else self._relax(mine, i1, k1)
                continue
            self.clock += 1
            done0[k0] = done1[k1] = self.clock
            lo = min(k0, k1)
            T = lines[:, lo:lo + 2, 1:n + 1]
            sources[:, at0] = lines[:, k0 + step, 1 + sh0:n + 1 + sh0]
            sources[:, at1] = lines[:, k1 + step, 1 + sh1:n + 1 + sh1]
            length[at0, 0], length[at1, 0] = mine.length[i0, k0], mine.length[i1, k1]
            change = self.reduce(T, _grown(sources, length, mine.across, along_sq, along_2))
            if change is not None:
                for h, k in ((at0, k0), (at1, k1)):
                    if change[h].any():
                        changed += 1
                        self._changed(mine, k, T[:, h], change[h])
        return changed

    def _relax(self, mine: _Layout, i: int, k: int) -> int:
        """Relax line ``k`` of ``mine`` from its source for the offset of index ``i``, in place
        (through views); returns 1 if it changed, else 0."""
        self.clock += 1
        mine.done[i, k] = self.clock
        n, j, shift = mine.n, k + mine.step[i], mine.shift[i]
        T = mine.lines[:, k:k + 1, 1:n + 1]
        S = mine.lines[:, j:j + 1, 1 + shift:n + 1 + shift]
        along = (mine.along_sq[i], mine.along_2[i]) if shift else ()
        change = self.reduce(T, _grown(S, mine.length[i, k], mine.across, *along))
        if change is None:
            return 0
        self._changed(mine, k, T[:, 0], change[0])
        return 1

    def _changed(self, mine: _Layout, k: int, line: np.ndarray, change: np.ndarray) -> None:
        """Line ``k`` of ``mine`` changed at the nodes ``change`` (its new tensors ``line``,
        ``(3, n)``): copy it to the other layout and stamp both."""
        other = self.rows if mine is self.cols else self.cols
        other.lines[:, :, k + 1] = line
        mine.modified[k] = other.modified[change] = self.clock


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


def regrade_from(field: "Graded", abc, touched: np.ndarray, swept: bool, max_sweeps: int = MAX_PASSES
                 ) -> Tuple[Tuple[np.ndarray, np.ndarray, np.ndarray], bool]:
    """The grid sweeps of ``field`` run again on its node tensors ``abc`` (components, flat or
    ``(ny, nx)``) after the nodes ``touched`` (flat indices) were refined: from their lines
    only while ``field`` and the re-sweeps before this one (``swept``) converged, else on
    every line; at most ``max_sweeps`` passes, compiled as ``field``'s were (its first call
    decided whether this process pays numba's start-up).  Returns the tensors (contiguous,
    ``(ny, nx)``) and whether these sweeps converged too (what :mod:`.turning` and
    :mod:`.hold` do after refining nodes)."""
    ny, nx = field.shape
    sweeps = _Sweeps(*(np.reshape(v, (ny, nx)).copy() for v in abc), field.xs, field.ys, float(np.log(field.beta)),
                     False, compiled=getattr(field, "compiled", None))
    if swept and field.converged:   # only the refined nodes' lines can have moved
        sweeps.start_from(touched)
    for _ in range(max_sweeps):
        if not sweeps.sweep_pass():
            break
    else:
        swept = False
    return tuple(np.ascontiguousarray(v) for v in sweeps.tensors()), swept


def update_log(work: Graded, abc, nodes: Optional[np.ndarray]) -> None:
    """Set ``work``'s log tensors (what it interpolates) to the log of ``abc`` at ``nodes``
    (flat indices: the nodes whose tensors changed, so that ``work._log`` stays the log of
    ``abc`` everywhere; None: every node, new arrays)."""
    if nodes is None:
        work._log = tuple(np.array(L) for L in spectral_abc(*(v.ravel() for v in abc), np.log))
        return
    for L, v in zip(work._log, spectral_abc(*(v.ravel()[nodes] for v in abc), np.log)):
        L[nodes] = v


class Graded(Metric):
    """See :func:`graded`.  Attributes: ``xs``, ``ys`` (the grid lines), ``shape`` (ny, nx)
    of the grid, ``passes`` run, ``converged`` (the last pass changed no node, so the bound
    of the module docstring holds on every grid edge; False when ``max_passes`` stopped the
    sweeps first, and then ``describe()`` says so), ``compiled`` (the sweeps ran compiled,
    numba), ``coarsened`` (the factor by which ``max_nodes`` widened the
    lines; 1 when it did not), ``seconds`` spent, ``h_min``/``h_max`` of the graded grid."""

    def __init__(self, metric: MetricFn, beta: float, bounds: Bounds,
                 max_nodes: int = 1_000_000, max_passes: int = MAX_PASSES, keep_directions: bool = False):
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
        self.passes, self.converged = 0, False
        self.compiled = sweeps.compiled is not None
        if not self.compiled and not self.keep_directions:
            global _numpy_gradings
            _numpy_gradings += 1
        while self.passes < max_passes and not self.converged:
            self.passes += 1
            self.converged = not sweeps.sweep_pass()
        la, lb, lc = spectral_abc(*sweeps.tensors(), np.log)
        # log M at the nodes, flat (row i, column j at i * nx + j): _eval gathers the cell
        # corners by one flat index, not by (i, j) pairs (1.5-2x faster)
        self._log = la.ravel(), lb.ravel(), lc.ravel()
        # the eigenvalues of log M are the logs of M's (cheaper than eig_abc on the grid)
        mid, rad = 0.5 * (la + lc), np.hypot(0.5 * (la - lc), lb)
        self.h_min = float(np.exp(-0.5 * (mid + rad).max()))
        if self.raw.h_min is not None:
            self.h_min = min(self.h_min, float(self.raw.h_min))
        self.h_max = float(np.exp(-0.5 * (mid - rad).min()))
        self.seconds = time.perf_counter() - start

    def _refined_from(self, source: "Graded", log_abc, seconds: float, swept: bool) -> None:
        """Become ``source`` with its node tensors refined to the logs ``log_abc`` (flat
        components), by a step that took ``seconds`` and whose re-sweeps converged or not
        (``swept``): the size estimates from the new tensors (:mod:`.turning`, :mod:`.hold`)."""
        self.__dict__.update(source.__dict__)
        self.converged = bool(source.converged and swept)
        self._log = log_abc
        la, lb, lc = log_abc
        mid, rad = 0.5 * (la + lc), np.hypot(0.5 * (la - lc), lb)
        self.h_min = min(source.h_min, float(np.exp(-0.5 * (mid + rad).max())))
        self.h_max = float(np.exp(-0.5 * (mid - rad).min()))
        self.seconds = source.seconds + seconds

    def grid_tensors(self) -> np.ndarray:
        """The graded tensors at the grid nodes, shape ``(ny, nx, 2, 2)``."""
        return join(*spectral_abc(*(L.reshape(self.shape) for L in self._log), np.exp))

    def _eval(self, pts: np.ndarray) -> np.ndarray:
        return join(*self.eval_abc(pts))

    def eval_abc(self, pts: np.ndarray) -> Abc:
        """The field at ``pts`` (N, 2) as its components ``(a, b, c)``, contiguous (what
        ``_eval`` stacks into tensors; ``metric.turning`` intersects them as they are)."""
        xs, ys = self.xs, self.ys
        x = np.clip(pts[:, 0], xs[0], xs[-1])
        y = np.clip(pts[:, 1], ys[0], ys[-1])
        j = np.clip(np.searchsorted(xs, x, side="right") - 1, 0, len(xs) - 2)
        i = np.clip(np.searchsorted(ys, y, side="right") - 1, 0, len(ys) - 2)
        u = (x - xs[j]) / (xs[j + 1] - xs[j])
        v = (y - ys[i]) / (ys[i + 1] - ys[i])
        w00, w01, w10, w11 = (1 - u) * (1 - v), u * (1 - v), (1 - u) * v, u * v
        c00 = i * len(xs) + j
        c01, c10 = c00 + 1, c00 + len(xs)
        c11 = c10 + 1
        comps = [L.take(c00) * w00 + L.take(c01) * w01 + L.take(c10) * w10 + L.take(c11) * w11
                 for L in self._log]
        return spectral_abc(*comps, np.exp)

    def describe(self) -> str:
        ny, nx = self.shape
        state = "" if self.converged else ", not converged"
        return f"graded(beta={self.beta:g}, grid {nx}x{ny}, {self.passes} passes{state}) of {self.raw.describe()}"


def graded(metric: MetricFn, beta: float, bounds: Bounds, max_nodes: int = 1_000_000,
           max_passes: int = MAX_PASSES, keep_directions: bool = False) -> Graded:
    """``metric`` with its gradation bounded: sizes grow by at most ``1 + ln(beta)`` per unit
    of metric length (rate ``ln beta``; see the module docstring), on ``bounds`` =
    ``(xmin, ymin, xmax, ymax)`` or an object with ``.bbox`` (e.g. a Domain).

    ``beta`` >= 1 (1.3 in MMG and anisomesh's default, `anisomesh.defaults.DEFAULT_GRADATION`); ``max_nodes`` caps the
    background grid, ``max_passes`` the sweep passes (the result's ``converged`` tells whether
    they finished).  Never coarser than ``metric`` at the grid nodes.
    ``keep_directions`` switches from the full intersection to the direction-preserving
    reduction (see the module docstring): less refinement where the metric turns, but the
    growth bound then holds only along the principal directions.
    """
    return Graded(metric, beta, bounds, max_nodes=max_nodes, max_passes=max_passes,
                  keep_directions=keep_directions)
