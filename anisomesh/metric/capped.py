"""The graded field capped by its input at every query point: never coarser than ``SLACK``
times the input, between the gradation grid's nodes included.

The gradation grid (:mod:`.gradation`) is never coarser than its input at its nodes; between
them it interpolates, and a front or a size kink narrower than a cell is lost there.  Measured
at the mesh vertices of the campaign's valid cases (seeds 1..400, main of 2026-12-18), the
mesh's metric allowed sizes over 1.15x the input's in 53 of about 300 cases, nearly every
front among them (up to 2.6x, seed 168; a size that grows linearly off a circle, with its
kink between grid nodes).  :class:`InputCapped` intersects the graded field with the input
(scaled by ``1 / SLACK**2``) wherever the graded field is coarser than that, so no size of
``mesh.metric`` exceeds ``SLACK`` times a size the input asks for, at any point; where it
does not bind (nearly everywhere) the field is the graded one, bit for bit.  An intersection of
inputs caps part by part (the result is at least as fine as each part), and each part is
evaluated only where its :meth:`~.fields.Metric.size_floor` (a cheap lower bound of its
smallest size) leaves the cap room to bind: a boundary layer's curve projection is then paid
near its walls only.

The cap alone brings back the unresolved feature without the graded halo the refiner needs
around it (the campaign's fronts made up to 3.4x their count, seed 200): the grid is first
refined at its nodes by :func:`.hold.hold_to_input`, so that the cap only trims what lies
between the checked points.  A boundary layer caps in its graded form, without the node
check (see :func:`.turning.grade_for_domain`).
"""
from __future__ import annotations

import numpy as np

from .fields import Intersection, Metric, as_metric
from .tensors import eig_abc, intersect_abc, join, split

#: largest factor by which a size of the capped field may exceed the input's, in any direction
SLACK = 1.1


class InputCapped(Metric):
    """``graded`` intersected with ``source / slack**2`` where it is coarser than that (see
    the module docstring).  ``source`` is the input the mesh must not be coarser than (the
    user's metric after clamping); the size estimates are the graded field's, and
    ``graded`` is kept for what needs the grid itself."""

    def __init__(self, graded: Metric, source, slack: float = SLACK):
        self.graded, self.source = graded, as_metric(source)
        #: the input's parts, each capped in turn (the result is at least as fine as each):
        #: a boundary layer's is evaluated only near its walls, whatever the other parts ask
        self.parts = list(self.source.metrics) if type(self.source) is Intersection else [self.source]
        self.slack = float(slack)
        self.weight = 1.0 / self.slack ** 2
        self.h_min, self.h_max = graded.h_min, graded.h_max
        self.compiled = bool(getattr(graded, "compiled", False))

    def _eval(self, pts: np.ndarray) -> np.ndarray:
        G = np.asarray(self.graded(pts), dtype=float)
        for part in self.parts:
            G = self._cap(G, part, pts)
        return G

    def _cap(self, G: np.ndarray, part: Metric, pts: np.ndarray) -> np.ndarray:
        """``G`` intersected with ``part / slack**2`` where that binds, ``part`` evaluated
        only where its size floor leaves the cap room to bind."""
        ask = np.arange(len(pts))
        # the cap cannot bind where every size the part asks for, times the slack, is at
        # least the capped field's largest (a boundary layer far from its walls); where a
        # size is surely below that, the floor need not be tight (``enough``, with a margin
        # for the rounding of the test)
        largest = 1.0 / np.sqrt(np.maximum(eig_abc(*split(G))[1], 1e-300))
        floor = part.size_floor(pts, largest * ((1.0 - 1e-12) / self.slack))
        if floor is not None:
            ask = np.flatnonzero(floor * self.slack < largest)
            if not len(ask):
                return G
        S = np.asarray(part(pts[ask]), dtype=float) * self.weight
        (ra, rb, rc), gain = intersect_abc(*split(G[ask]), *split(S), return_gain=True)
        hit = gain > 1.0
        if hit.any():
            G = G.copy()
            G[ask[hit]] = join(ra[hit], rb[hit], rc[hit])
        return G

    def describe(self) -> str:
        return f"{self.graded.describe()}, capped at {self.slack:g}x the input's sizes"
