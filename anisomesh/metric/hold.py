"""The gradation grid refined at its nodes where, between them, it is coarser than its input.

:mod:`.gradation` makes the graded field never coarser than its input at the grid's nodes and
interpolates the node tensors between them; where the input changes within a cell (a front
or a size kink narrower than the grid's spacing) the interpolated field is coarser than the
input there, and the graded halo the refiner needs about such a feature is missing too.

:func:`hold_to_input` checks the graded field against the input at the centre of every grid
cell near the domain (the point furthest from the nodes) and, where it is coarser than
:data:`SLACK` times a size the input asks for, refines the cell's corners (the nodes the
interpolation there reads) by the input's tensor grown to each node by the gradation law
(``grow(S, x_node - x)``, :mod:`.gradation`'s own bound), then runs the grid sweeps again
from the refined nodes, so that the result stays graded.  Points whose shortfall persists
(the growth to the nodes, or the log-Euclidean mean of tensors turned against each other)
are taken again, from round :data:`EXACT_FROM` on without the growth.  Intersection only
refines: the result is never coarser than the graded field at the nodes, and the rounds
revisit only the points found coarser at first (refined nodes make the field finer).  What lies between the cell
centres (a kink narrower than a cell, off its centre) is left to the cap of :mod:`.capped`;
without this step the cap alone made the campaign's fronts up to 3.4x their count (seed 200:
1,494 triangles, 523 with it).  A field that needs nothing is returned itself.
"""
from __future__ import annotations

import time
from typing import Optional, Sequence

import numpy as np

from .capped import SLACK
from .fields import MetricFn
from .gradation import Graded, regrade_from, update_log
from .pencil import SCREEN_MARGIN, pencil
from .tensors import intersect_abc, spectral_abc, split

#: rounds of (check, refine, sweep); from round ``EXACT_FROM`` on, a point's nodes take the
#: input's tensor itself, not grown
MAX_ROUNDS, EXACT_FROM = 6, 2


class InputHeld(Graded):
    """A :class:`Graded` field refined at its nodes so that between them it stays within
    :data:`SLACK` of its input (module docstring); ``held_nodes`` counts the nodes refined,
    ``unheld_points`` the checked points still coarser when the rounds ran out."""

    def __init__(self, source: Graded, log_abc, held_nodes: int, unheld: int, seconds: float, swept: bool):
        self._refined_from(source, log_abc, seconds, swept)
        self.held_nodes, self.unheld_points = int(held_nodes), int(unheld)

    def describe(self) -> str:
        return f"input-held ({self.held_nodes} nodes) {super().describe()}"


def _check_points(field: Graded, regions: Optional[Sequence]):
    """The centres of the grid's cells: ``(points (K, 2), nodes (K, 4))``, the flat indices of
    each cell's corners (what the interpolation at its centre reads), restricted to the cells
    near ``regions`` when given."""
    xs, ys = field.xs, field.ys
    ny, nx = field.shape
    node = np.arange(ny * nx).reshape(ny, nx)
    X, Y = np.meshgrid(0.5 * (xs[:-1] + xs[1:]), 0.5 * (ys[:-1] + ys[1:]))
    pts = np.column_stack([X.ravel(), Y.ravel()])
    nodes = np.column_stack([node[:-1, :-1].ravel(), node[:-1, 1:].ravel(),
                             node[1:, :-1].ravel(), node[1:, 1:].ravel()])
    if regions is not None:
        from .turning import nodes_near
        near = nodes_near(field, regions, pts)
        if not near.all():
            pts, nodes = pts[near], nodes[near]
    return pts, nodes


def _coarser_at_centres(field: Graded, pts: np.ndarray, corner: np.ndarray, S) -> np.ndarray:
    """Which of the cell centres ``pts`` (corners ``corner``) the graded field is coarser at
    than the tensors ``S``: where ``intersect_abc``'s gain of ``S`` over ``field.eval_abc``
    exceeds 1.  A screen first takes the field at each centre from its cell's corner logs
    (the bilinear weights there are 1/4: no cell search) and the gain from the pencil (no
    intersection), and keeps what comes within :data:`SCREEN_MARGIN` of 1 (both differ from
    the exact values in the last bits only); the exact test runs on those.  On shock_fine's
    million cells the test took 0.49 s of the hold's 0.87 s, all of them held already."""
    logs = field._log
    mean = [0.25 * (L[corner[:, 0]] + L[corner[:, 1]] + L[corner[:, 2]] + L[corner[:, 3]]) for L in logs]
    near = np.flatnonzero(pencil(*spectral_abc(*mean, np.exp), *S)[0] > 1.0 - SCREEN_MARGIN)
    gain = intersect_abc(*field.eval_abc(pts[near]), *(v[near] for v in S), return_gain=True)[1]
    return near[gain > 1.0]


def _grown_to(S, x: np.ndarray, at: np.ndarray, log_beta: float):
    """``grow(S, at - x)``: the tensors ``S`` (components) at points ``x`` carried to the
    points ``at`` by the gradation law ``S / (1 + ln(beta) |at - x|_S)^2``."""
    a, b, c = S
    v = at - x
    d = np.sqrt(np.maximum(a * v[:, 0] ** 2 + 2.0 * b * v[:, 0] * v[:, 1] + c * v[:, 1] ** 2, 0.0))
    w = (1.0 + log_beta * d) ** -2
    return a * w, b * w, c * w


def hold_to_input(field: Graded, regions: Optional[Sequence] = None, source: Optional[MetricFn] = None,
                  slack: float = SLACK) -> Graded:
    """``field`` refined at its nodes so that at the centres of its grid cells near
    ``regions`` (a Domain's ``.regions``; all when None) no size exceeds ``slack`` times the
    input's (``source``; ``field.raw``, what was graded, when None); ``field`` itself when
    nothing needs it (module docstring)."""
    if not isinstance(field, Graded) or field.keep_directions:
        return field
    start = time.perf_counter()
    pts, corner = _check_points(field, regions)
    if not len(pts):
        return field
    weight = 1.0 / float(slack) ** 2
    source = field.raw if source is None else source
    S = tuple(v * weight for v in split(np.asarray(source(pts), dtype=float)))
    # refining nodes only makes the field finer: the points it holds now stay held
    bad = _coarser_at_centres(field, pts, corner, S)
    if not len(bad):
        return field
    pts, corner, S = pts[bad], corner[bad], tuple(v[bad] for v in S)
    log_beta = float(np.log(field.beta))
    ny, nx = field.shape
    X, Y = np.meshgrid(field.xs, field.ys)
    P = np.column_stack([X.ravel(), Y.ravel()])
    abc = tuple(np.ascontiguousarray(v).ravel() for v in split(field.grid_tensors()))
    work = Graded.__new__(Graded)
    work.__dict__.update(field.__dict__)
    work._log = tuple(np.array(L) for L in field._log)
    held = np.zeros(ny * nx, dtype=bool)
    swept, unheld = True, 0
    for round_ in range(MAX_ROUNDS):
        G = work.eval_abc(pts)
        gain = intersect_abc(*G, *S, return_gain=True)[1]
        bad = np.flatnonzero(gain > 1.0)
        unheld = len(bad)
        if not unheld or round_ == MAX_ROUNDS - 1:
            break
        touched = _refine_nodes(abc, P, pts[bad], corner[bad], tuple(s[bad] for s in S),
                                None if round_ >= EXACT_FROM else log_beta)
        held[touched] = True
        again, swept = regrade_from(field, abc, touched, swept)
        again = tuple(v.ravel() for v in again)
        # the refined nodes and those the sweeps changed after them
        moved = np.union1d(touched, np.flatnonzero((again[0] != abc[0]) | (again[1] != abc[1])
                                                    | (again[2] != abc[2])))
        abc = again
        update_log(work, abc, moved)
    if not held.any():
        return field
    return InputHeld(field, work._log, int(held.sum()), unheld, time.perf_counter() - start, swept)


def _refine_nodes(abc, P: np.ndarray, x: np.ndarray, corner: np.ndarray, S, log_beta: Optional[float]
                  ) -> np.ndarray:
    """Intersect the node tensors ``abc`` (flat components, changed in place) at the nodes
    ``corner`` (K, 4) of the points ``x`` with the tensors ``S`` there, grown to each node
    (``log_beta``; None: not grown); returns the nodes changed.  A node read by several points
    takes them one after the other."""
    a, b, c = abc
    nodes = corner.ravel()
    src = np.repeat(np.arange(len(x)), corner.shape[1])
    # the (node, point) pairs by node, then point: the order the intersections compose in
    key = np.sort(nodes * len(x) + src)
    nodes, src = key // len(x), key % len(x)
    changed = []
    while len(nodes):
        # one pair per node at a time: a node's intersections compose in sequence
        first = np.unique(nodes, return_index=True)[1]
        n, s = nodes[first], src[first]
        T = tuple(v[s] for v in S)
        if log_beta is not None:
            T = _grown_to(T, x[s], P[n], log_beta)
        (ra, rb, rc), g = intersect_abc(a[n], b[n], c[n], *T, return_gain=True)
        hit = g > 1.0
        a[n[hit]], b[n[hit]], c[n[hit]] = ra[hit], rb[hit], rc[hit]
        changed.append(n[hit])
        rest = np.ones(len(nodes), dtype=bool)
        rest[first] = False
        nodes, src = nodes[rest], src[rest]
    return np.unique(np.concatenate(changed)) if changed else np.zeros(0, dtype=np.int64)
