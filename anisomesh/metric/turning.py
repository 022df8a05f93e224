"""The gradation bound along the metric's long directions, where the grid cannot carry it.

:mod:`~anisomesh.metric.gradation` bounds growth between the 8 neighbours of a rectilinear
grid, and the bound composes along grid paths.  Where a thin metric is oblique to the grid
axes, the grid path between two points one unit apart *along* the long direction is a
staircase of steps across it, each about a unit long in the metric: the path is many units
long, and the bound it carries is void.  Such a field may turn arbitrarily fast along its long
direction.  Campaign seed 170 (a 46:1 field whose direction turns by 1.07 rad per length unit)
was graded on a converged 721 x 393 grid, yet its mesh edges, 0.7 metric units long (median),
joined vertex tensors whose relative distortion had a median of 1.34 and a 90th percentile of
2.0; the refiner kept inserting (poor in one vertex metric and good in the others, 75 % of its
pure-poor violators; 92k sites after 100 s where 10k were expected) and did not finish.

:func:`bound_turning` sets the missing constraint at every node ``x`` of a graded grid where
the field is thin and oblique (anisotropy times ``min(|sin|, |cos|)`` of its long direction's
angle above 1; elsewhere the grid's axis paths carry the bound): for the points ``y = x +/- s
h1 e1`` (``e1`` the long direction, ``h1`` the size along it, ``s`` in :data:`SCALES`), the
tensor at ``x`` is intersected with ``grow(M(y), x - y) = M(y) / (1 + ln(beta) d)^2`` (``d``
the metric length of ``x - y`` in ``M(y)``), the gradation's own law, wherever that asks for
more than a factor ``1 + TOL`` (squared length).  Intersection only refines, so the result is
never coarser than the graded field at the nodes.  The passes repeat on the nodes that changed
(their ``h1`` shrank, so nearer points now bind), then the grid sweeps run again from the
changed tensors (the neighbours of a refined node may now be too coarse), up to
:data:`MAX_ROUNDS` times.  A field that needs nothing is returned itself.
"""
from __future__ import annotations

import time
from typing import Optional, Sequence

import numpy as np

from ..geometry.arrangement import contains_points
from .boundary import contains_layer, with_graded_layers
from .capped import InputCapped
from .fields import Metric, MetricFn
from .gradation import Graded, graded, regrade_from, update_log
from .hold import hold_to_input
from .pencil import SCREEN_MARGIN, pencil
from .tensors import eig_abc, intersect_abc, split
from .turning_compiled import compiled_screen

#: distances, in units of the node's size along its long direction, at which the bound is set
#: (the binding one is about 1-1.5 units of the *bounded* size, which may be several times
#: smaller than the graded one)
SCALES = (2.0, 1.0, 0.5, 0.25, 0.125)
#: the bound is applied where it asks for more than this factor (squared metric length) beyond
#: the graded tensor: below it, the interpolation between nodes errs by as much
TOL = 0.05
#: slack of the bound (squared metric length): the bound is set as ``grow(M(y), x - y) /
#: SLACK``, to the accuracy the grid's own bound holds between its nodes
#: (``tests/test_gradation.py``: within 1.3x in squared length half a unit apart).  Seed 170
#: at 1: 38,603 triangles for 38,391 expected (20,889 before the bound), 13.9 s CPU; at 1.3:
#: 29,582 for 27,906, 13.0 s CPU; at 1.69: 44,466 for 24,296 (1.83x), 19.3 s CPU
SLACK = 1.3
#: passes of the bound over the changed nodes per round; rounds of (passes, grid sweeps)
MAX_PASSES, MAX_ROUNDS = 4, 2
#: sweep passes of the grid gradation after each round (as ``graded``)
MAX_SWEEPS = 50


class TurningBounded(Graded):
    """A :class:`Graded` field with the gradation bound also set along the long directions
    (see the module docstring); made by :func:`bound_turning`, evaluated like its source
    (log-Euclidean interpolation of the node tensors).  ``turned_nodes`` counts the nodes the
    bound refined; ``converged`` is False when the source's sweeps or those run again here
    stopped at their cap."""

    def __init__(self, source: Graded, log_abc, turned_nodes: int, seconds: float, swept: bool):
        self._refined_from(source, log_abc, seconds, swept)
        self.turned_nodes = int(turned_nodes)

    def describe(self) -> str:
        return f"turning-bounded ({self.turned_nodes} nodes) {super().describe()}"


def _candidates(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Flat indices of the nodes whose tensors are thin and oblique to the grid axes:
    anisotropy times ``min(|sin|, |cos|)`` of the long direction's angle above 1."""
    lam_max, lam_min, theta = eig_abc(a, b, c)
    ratio = np.sqrt(lam_max / lam_min)
    return np.flatnonzero(ratio * np.minimum(np.abs(np.sin(theta)), np.abs(np.cos(theta))) > 1.0)


def nodes_near(field: Graded, regions: Sequence, points: np.ndarray) -> np.ndarray:
    """Which of the grid nodes at ``points`` (N, 2) lie within two cell diagonals of the ``regions``
    (shapely polygons, a Domain's ``.regions``): the nodes of every cell the domain meets,
    whose tensors the mesh's metric interpolates.  The bound is needed there only: a thin
    curved domain (campaign seed 357, an annular sector 0.003 thick) covers a thousandth of
    its bounding box's grid, whose 840k oblique nodes took 23 s CPU of bounding.  When the
    grid's box lies inside that neighbourhood (a domain that fills its box: the bench's shock
    cases), all are near, without the point test (0.13 s for a million)."""
    from shapely.geometry import box
    from shapely.ops import unary_union
    margin = 2.0 * float(np.hypot(np.diff(field.xs).max(initial=0.0), np.diff(field.ys).max(initial=0.0)))
    near = unary_union(list(regions)).buffer(margin, resolution=2)
    hull = box(field.xs[0], field.ys[0], field.xs[-1], field.ys[-1])
    if hull.within(near) and not hull.boundary.intersects(near.boundary):
        return np.ones(len(points), dtype=bool)
    return contains_points(near, points)


def _bounds(field: Graded, x: np.ndarray, lam_min: np.ndarray, theta: np.ndarray, log_beta: float):
    """The bounds at the points ``x`` (N, 2) whose tensors have smallest eigenvalue ``lam_min``
    and long direction at angle ``theta + pi/2``: for each scale of :data:`SCALES` and each
    side, ``grow(M(y), x - y) / SLACK`` (components) for ``y = x -/+ s h1 e1``."""
    h1 = 1.0 / np.sqrt(lam_min)
    e1 = np.column_stack([-np.sin(theta), np.cos(theta)])   # the long direction (lam_min's)
    for s in SCALES:
        for sign in (1.0, -1.0):
            v = (-sign * s * h1)[:, None] * e1                   # x - y
            ga, gb, gc = field.eval_abc(x - v)
            d = np.sqrt(ga * v[:, 0] ** 2 + 2.0 * gb * v[:, 0] * v[:, 1] + gc * v[:, 1] ** 2)
            w = (1.0 + log_beta * d) ** -2 / SLACK
            yield ga * w, gb * w, gc * w


def _screen(field: Graded, x: np.ndarray, ta, tb, tc, lam_min, theta, log_beta: float,
            nodes: np.ndarray) -> np.ndarray:
    """The largest gain of the bounds at ``x`` (:func:`_bounds`) against the tensors ``(ta, tb,
    tc)`` there: compiled (``metric.turning_compiled``) when the field's sweeps were, since
    the process has then paid numba's start-up; numpy otherwise.  ``nodes``: the flat grid
    indices of the points ``x``."""
    compiled = compiled_screen() if getattr(field, "compiled", False) else None
    if compiled is not None:
        h1 = 1.0 / np.sqrt(lam_min)
        return compiled(field.xs, field.ys, *field._log, np.ascontiguousarray(x[:, 0]),
                        np.ascontiguousarray(x[:, 1]), -np.sin(theta), np.cos(theta), h1,
                        ta, tb, tc, np.array(SCALES), log_beta, SLACK, nodes)
    screen = np.zeros(len(x))
    for ga, gb, gc in _bounds(field, x, lam_min, theta, log_beta):
        screen = np.maximum(screen, pencil(ta, tb, tc, ga, gb, gc)[0])
    return screen


def _bound_pass(field: Graded, P: np.ndarray, abc, nodes: np.ndarray, log_beta: float) -> np.ndarray:
    """One pass of the bound over ``nodes`` (flat indices; the tensors ``abc`` of all nodes
    are updated in place, ``field`` is evaluated as it stands); returns the nodes changed.

    A node changes when one of its bounds, intersected in turn into its tensor, asks for more
    than ``1 + TOL``.  Each intersection only refines, so the gain of a bound against the
    running result is at most its gain against the node's own tensor: the nodes whose bounds
    all stay below the threshold against their own tensor (the largest generalised eigenvalue,
    ``metric.pencil``; on ``shock_fine`` 98% of the 487k candidates) are screened out before
    the intersections, which run on the rest as they ran on all.  The kept nodes' bounds are
    evaluated again for them rather than stored for every candidate (30 arrays of the
    candidates' length: 117 MB on ``shock_fine``, for the 2% that pass)."""
    a, b, c = (X.ravel() for X in abc)
    ta, tb, tc = a[nodes], b[nodes], c[nodes]
    _, lam_min, theta = eig_abc(ta, tb, tc)
    x = P[nodes]
    screen = _screen(field, x, ta, tb, tc, lam_min, theta, log_beta, nodes)
    keep = screen > (1.0 + TOL) * (1.0 - SCREEN_MARGIN)
    nodes, lam_min, theta, x = nodes[keep], lam_min[keep], theta[keep], x[keep]
    ta, tb, tc = ta[keep], tb[keep], tc[keep]
    gain = np.ones(len(nodes))
    ra, rb, rc = ta.copy(), tb.copy(), tc.copy()
    for ga, gb, gc in _bounds(field, x, lam_min, theta, log_beta):
        (ra, rb, rc), g = intersect_abc(ra, rb, rc, ga, gb, gc, return_gain=True)
        gain = np.maximum(gain, g)
    hit = gain > 1.0 + TOL
    changed = nodes[hit]
    a[changed], b[changed], c[changed] = ra[hit], rb[hit], rc[hit]
    return changed


def bound_turning(field: Graded, regions: Optional[Sequence] = None) -> Graded:
    """``field`` (a converged :class:`Graded`) with the gradation bound set along its long
    directions where the grid's paths cannot carry it (module docstring), at the nodes near
    ``regions`` (a Domain's ``.regions``, :func:`nodes_near`; all nodes when None);
    ``field`` itself when that bound asks for nothing."""
    if not isinstance(field, Graded) or field.keep_directions:
        return field
    start = time.perf_counter()
    log_beta = float(np.log(field.beta))
    ny, nx = field.shape
    X, Y = np.meshgrid(field.xs, field.ys)
    P = np.column_stack([X.ravel(), Y.ravel()])
    abc = tuple(np.ascontiguousarray(v) for v in split(field.grid_tensors()))
    work = Graded.__new__(Graded)
    work.__dict__.update(field.__dict__)
    turned = np.zeros(ny * nx, dtype=bool)
    swept, logged = True, False
    nodes = _candidates(*(v.ravel() for v in abc))
    if len(nodes) and regions is not None:
        near = nodes_near(field, regions, P[nodes])
        nodes = nodes if near.all() else nodes[near]
    for _ in range(MAX_ROUNDS):
        changed_round = []
        for _ in range(MAX_PASSES):
            if not len(nodes):
                break
            nodes = _bound_pass(work, P, abc, nodes, log_beta)
            changed_round.append(nodes)
            # the first update is of every node: work starts with the source's logs, of which
            # abc is the exp (their log differs from them by rounding)
            update_log(work, abc, nodes if logged else None)
            logged = True
        if not changed_round or not len(np.concatenate(changed_round)):
            break
        touched = np.unique(np.concatenate(changed_round))
        turned[touched] = True
        graded_again, swept = regrade_from(field, abc, touched, swept, MAX_SWEEPS)
        moved = np.flatnonzero((graded_again[0] != abc[0]) | (graded_again[1] != abc[1])
                               | (graded_again[2] != abc[2]))
        abc = graded_again
        update_log(work, abc, moved)
        # the changed nodes again: their sizes shrank, so nearer points may bind now
        nodes = _candidates(*(v.ravel()[touched] for v in abc))
        nodes = touched[nodes]
    if not turned.any():
        return field
    return TurningBounded(field, work._log, int(turned.sum()), time.perf_counter() - start, swept)


def grade_for_domain(field, beta: float, domain, input_metric: Optional[MetricFn] = None) -> Metric:
    """``field`` graded with factor ``beta`` over ``domain``'s bounding box, then bounded
    along its long directions near the domain (:func:`bound_turning`): the field
    :func:`anisomesh.generate` meshes for after conformity and clamping (``mesh.metric``), and
    the one the benchmark hands every mesher.

    With ``input_metric`` (the user's metric after clamping, which ``field`` refines) the
    result is also held to it between the grid's nodes, so that no size exceeds
    :data:`.capped.SLACK` times the input's anywhere: the grid is refined at its nodes where
    it is coarser at the centres of its cells (:func:`.hold.hold_to_input`), then
    capped at every point (:class:`.capped.InputCapped`).  A boundary layer caps in its
    graded form (:meth:`.boundary.BoundaryLayer.graded_form`: growth across at most the
    gradation's, the tangential size bounded about open ends), which is finer than the layer:
    capped by the raw layer, refinement stalled where the layer's rows fan about an open end
    or grow faster than the gradation allows (campaign seeds 105 and 185: ``refinement
    stagnated``; 393 did not finish).  An input with a layer skips the node check: it would
    cost a curve projection per checked point (28 s on seed 105's million-node grid)."""
    grid = graded(field, beta, domain.bbox)
    if input_metric is None:
        return bound_turning(grid, domain.regions)
    if contains_layer(input_metric):
        return InputCapped(bound_turning(grid, domain.regions), with_graded_layers(input_metric, beta))
    held = hold_to_input(grid, domain.regions, source=input_metric)
    return InputCapped(bound_turning(held, domain.regions), input_metric)
