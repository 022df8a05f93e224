"""Exception types of anisomesh; they are part of the public API.

Every error says *what* is wrong and *where* (curve index, point), so that a user can find
the offending input.  All derive from :class:`AnisomeshError`.
"""
from __future__ import annotations

from typing import Any, Optional, Sequence


class AnisomeshError(Exception):
    """Base class of every error raised by anisomesh."""


class GeometryError(AnisomeshError, ValueError):
    """A curve is invalid by itself: zero length, degenerate control data, NaN, bad knots.

    ``curve`` is the index of the curve in the input list (or None when unknown).
    """

    def __init__(self, message: str, curve: Optional[int] = None):
        super().__init__(message)
        self.curve = curve


class IntersectionError(GeometryError):
    """Two curves cross or overlap away from shared endpoints.

    ``curves`` holds both indices and ``point`` an (x, y) where they meet.
    """

    def __init__(self, message: str, curves: Sequence[int], point: Sequence[float]):
        super().__init__(message, curve=curves[0] if curves else None)
        self.curves = tuple(curves)
        self.point = tuple(float(c) for c in point)


class NoRegionError(GeometryError):
    """The curves bound no closed region to mesh."""


class MetricError(AnisomeshError, ValueError):
    """The metric is not symmetric positive definite, or NaN/inf, at ``point``."""

    def __init__(self, message: str, point: Optional[Sequence[float]] = None):
        super().__init__(message)
        self.point = None if point is None else tuple(float(c) for c in point)


class OptionError(AnisomeshError, ValueError):
    """An option of :func:`anisomesh.generate` (or of a builder) is out of its range.

    ``option`` is the argument's name and ``value`` what was given.
    """

    def __init__(self, message: str, option: str, value: Any = None):
        super().__init__(message)
        self.option = option
        self.value = value


class ExpressionError(AnisomeshError, ValueError):
    """A size expression could not be parsed or uses something not allowed."""


class SiteBudgetError(AnisomeshError):
    """The expected element count, or the refinement itself, exceeds ``max_sites``.

    When raised by refinement, ``mesh`` carries the partial mesh reached so far (or None
    when raised before meshing started, from the expected-count estimate).
    """

    def __init__(self, message: str, mesh: Any = None, expected: Optional[float] = None):
        super().__init__(message)
        self.mesh = mesh
        self.expected = expected


class RefinementError(AnisomeshError):
    """Refinement stagnated (violators that cannot be removed); ``mesh`` is the partial mesh."""

    def __init__(self, message: str, mesh: Any = None):
        super().__init__(message)
        self.mesh = mesh


class Cancelled(AnisomeshError):
    """The progress callback asked to stop; ``mesh`` is the partial mesh."""

    def __init__(self, message: str = "meshing cancelled", mesh: Any = None):
        super().__init__(message)
        self.mesh = mesh


class VerificationError(AnisomeshError):
    """A mesh made inside a multi-step run (:func:`anisomesh.adapt`) failed
    :func:`anisomesh.verify`; ``mesh`` is that mesh and ``report`` the verifier's report."""

    def __init__(self, message: str, mesh: Any = None, report: Any = None):
        super().__init__(message)
        self.mesh = mesh
        self.report = report
