"""Geometry of anisomesh: the curves, generic curve operations and the validated Domain (PRCG).

- :mod:`.curves`: ``Segment``, ``CircularArc``, ``EllipticalArc``, ``Bezier``, ``BSpline``;
- :mod:`.ops`: arc and metric length, splitting by metric length, projection, turning, ...;
- :class:`Domain`: validation, regions and the preprocessing into pieces.
"""
from __future__ import annotations

from . import ops
from .base import Curve, CurveProtocol
from .curves import BSpline, Bezier, CircularArc, EllipticalArc, Segment
from .domain import Domain

__all__ = ["Curve", "CurveProtocol", "Segment", "CircularArc", "EllipticalArc", "Bezier", "BSpline",
           "Domain", "ops"]
