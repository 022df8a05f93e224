"""The JSON case format: curves, isolated points, a metric and meshing options.

``load_case(path_or_dict) -> (domain, metric, options)``.  The format is documented in
``docs/json-format.md``.  Every error names its place in the document as a JSON path, e.g.
``curves[3].radius: must be > 0``; format errors raise :class:`CaseError`, invalid curves
:class:`~anisomesh.errors.GeometryError` (with ``curve`` = the index in ``curves``), invalid
metrics :class:`~anisomesh.errors.MetricError` or
:class:`~anisomesh.errors.ExpressionError`.  Errors found later by the Domain (crossings,
open chains) name curves by the same indices.
"""
from __future__ import annotations

import json
import math
import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import metric as am
from .errors import AnisomeshError, ExpressionError, GeometryError, MetricError
from .expr import compile_expression
from .geometry import Bezier, BSpline, CircularArc, Domain, EllipticalArc, Segment

_MISSING = object()
#: keys allowed in every object and ignored
FREE_KEYS = ("comment",)


class CaseError(AnisomeshError, ValueError):
    """The JSON document does not follow the format; ``path`` is where (e.g. ``options.max_sites``)."""

    def __init__(self, path: str, message: str):
        super().__init__(f"{path}: {message}" if path else message)
        self.path = path


# ----------------------------------------------------------------------------- field readers
def _obj(value: Any, path: str, allowed: Sequence[str]) -> Mapping:
    if not isinstance(value, Mapping):
        raise CaseError(path, f"must be an object, got {type(value).__name__}")
    unknown = [k for k in value if k not in allowed and k not in FREE_KEYS]
    if unknown:
        raise CaseError(f"{path}.{unknown[0]}" if path else unknown[0],
                        f"unknown key (allowed: {', '.join(allowed)})")
    return value


def _get(obj: Mapping, key: str, path: str, default: Any = _MISSING) -> Any:
    if key in obj:
        return obj[key]
    if default is _MISSING:
        raise CaseError(path, f"missing key {key!r}")
    return default


def _num(obj: Mapping, key: str, path: str, default: Any = _MISSING, positive: bool = False,
         minimum: Optional[float] = None) -> float:
    value = _get(obj, key, path, default)
    where = f"{path}.{key}" if path else key
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CaseError(where, f"must be a number, got {json.dumps(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise CaseError(where, "must be finite")
    if positive and not value > 0:
        raise CaseError(where, f"must be > 0, got {value:g}")
    if minimum is not None and value < minimum:
        raise CaseError(where, f"must be >= {minimum:g}, got {value:g}")
    return value


def _int(obj: Mapping, key: str, path: str, minimum: int) -> int:
    value = _get(obj, key, path)
    where = f"{path}.{key}" if path else key
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise CaseError(where, f"must be an integer >= {minimum}, got {json.dumps(value)}")
    return int(value)


def _point(value: Any, where: str) -> np.ndarray:
    ok = (isinstance(value, (list, tuple)) and len(value) == 2
          and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in value))
    if not ok or not all(math.isfinite(float(c)) for c in value):
        raise CaseError(where, f"must be a point [x, y] of finite numbers, got {json.dumps(value)}")
    return np.array([float(value[0]), float(value[1])])


def _points(value: Any, where: str, min_count: int = 0) -> np.ndarray:
    if not isinstance(value, (list, tuple)):
        raise CaseError(where, f"must be a list of points [[x, y], ...], got {type(value).__name__}")
    if len(value) < min_count:
        raise CaseError(where, f"needs at least {min_count} points, got {len(value)}")
    return np.array([_point(p, f"{where}[{i}]") for i, p in enumerate(value)]).reshape(-1, 2)


def _numbers(value: Any, where: str) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v)) for v in value):
        raise CaseError(where, f"must be a list of finite numbers, got {json.dumps(value)}")
    return np.array(value, dtype=float)


def _angle_units(obj: Mapping, path: str) -> float:
    """Factor from the object's angle unit to radians (``units``: "rad" default, or "deg")."""
    units = _get(obj, "units", path, "rad")
    if units not in ("rad", "deg"):
        raise CaseError(f"{path}.units", f"must be \"rad\" or \"deg\", got {json.dumps(units)}")
    return math.pi / 180.0 if units == "deg" else 1.0


# ----------------------------------------------------------------------------- curves
_CURVE_KEYS = {
    "segment": ("type", "id", "p0", "p1"),
    "arc": ("type", "id", "center", "radius", "start", "end", "units"),
    "circle": ("type", "id", "center", "radius"),
    "ellipse_arc": ("type", "id", "center", "a", "b", "rotation", "start", "end", "units"),
    "bezier": ("type", "id", "control_points"),
    "bspline": ("type", "id", "control_points", "knots", "degree", "weights"),
}


def _typed(spec: Any, path: str, keys: Mapping[str, Any], what: str) -> str:
    """The ``type`` of a curve or metric object, checked with the keys it may have."""
    if not isinstance(spec, Mapping):
        raise CaseError(path, f"must be an object, got {type(spec).__name__}")
    kind = _get(spec, "type", path)
    if kind not in keys:
        raise CaseError(f"{path}.type", f"unknown {what} type {json.dumps(kind)} "
                                        f"(known: {', '.join(keys)})")
    _obj(spec, path, keys[kind])
    return kind


def _curve(spec: Any, path: str):
    kind = _typed(spec, path, _CURVE_KEYS, "curve")
    if kind == "segment":
        return Segment(_point(_get(spec, "p0", path), f"{path}.p0"),
                       _point(_get(spec, "p1", path), f"{path}.p1"))
    if kind == "circle":
        return CircularArc(_point(_get(spec, "center", path), f"{path}.center"),
                           _num(spec, "radius", path, positive=True), 0.0, 2.0 * math.pi)
    if kind == "arc":
        f = _angle_units(spec, path)
        return CircularArc(_point(_get(spec, "center", path), f"{path}.center"),
                           _num(spec, "radius", path, positive=True),
                           f * _num(spec, "start", path), f * _num(spec, "end", path))
    if kind == "ellipse_arc":
        f = _angle_units(spec, path)
        return EllipticalArc(_point(_get(spec, "center", path), f"{path}.center"),
                             _num(spec, "a", path, positive=True), _num(spec, "b", path, positive=True),
                             f * _num(spec, "rotation", path, 0.0),
                             f * _num(spec, "start", path), f * _num(spec, "end", path))
    ctrl = _points(_get(spec, "control_points", path), f"{path}.control_points", min_count=2)
    if kind == "bezier":
        return Bezier(ctrl)
    degree = _int(spec, "degree", path, minimum=1)
    knots = _numbers(_get(spec, "knots", path), f"{path}.knots")
    if len(knots) != len(ctrl) + degree + 1:
        raise CaseError(f"{path}.knots", f"needs len(control_points) + degree + 1 = "
                                         f"{len(ctrl) + degree + 1} values, got {len(knots)}")
    weights = spec.get("weights")
    if weights is not None:
        weights = _numbers(weights, f"{path}.weights")
        if len(weights) != len(ctrl):
            raise CaseError(f"{path}.weights", f"needs one weight per control point ({len(ctrl)}), "
                                               f"got {len(weights)}")
        if (weights <= 0).any():
            raise CaseError(f"{path}.weights", "must all be > 0")
    return BSpline(ctrl, knots, degree, weights=weights)


def _curves(specs: Any) -> Tuple[List, Dict[str, int]]:
    if not isinstance(specs, (list, tuple)) or not specs:
        raise CaseError("curves", "must be a non-empty list of curve objects")
    curves, ids = [], {}
    for i, spec in enumerate(specs):
        path = f"curves[{i}]"
        try:
            curves.append(_curve(spec, path))
        except GeometryError as exc:
            raise GeometryError(f"{path}: {exc}", curve=i) from None
        cid = spec.get("id") if isinstance(spec, Mapping) else None
        if cid is not None:
            if not isinstance(cid, str) or not cid:
                raise CaseError(f"{path}.id", f"must be a non-empty string, got {json.dumps(cid)}")
            if cid in ids:
                raise CaseError(f"{path}.id", f"duplicate id {cid!r} (also curves[{ids[cid]}])")
            ids[cid] = i
    return curves, ids


# ----------------------------------------------------------------------------- metric
_METRIC_KEYS = {
    "constant": ("type", "h1", "h2", "angle", "units"),
    "sizes": ("type", "h1", "h2", "angle", "units"),
    "boundary_layer": ("type", "curves", "h_normal", "h_tangent", "growth", "thickness"),
    "intersect": ("type", "metrics"),
}


def _expression(spec: Mapping, key: str, path: str, default: Any = _MISSING) -> str:
    value = _get(spec, key, path, default)
    if isinstance(value, bool) or not isinstance(value, (str, int, float)):
        raise CaseError(f"{path}.{key}", f"must be an expression string or a number, got {json.dumps(value)}")
    return repr(float(value)) if not isinstance(value, str) else value


def _metric(spec: Any, path: str, curves: List, ids: Dict[str, int]) -> am.Metric:
    kind = _typed(spec, path, _METRIC_KEYS, "metric")
    if kind == "constant":
        f = _angle_units(spec, path)
        return am.constant(_num(spec, "h1", path, positive=True), _num(spec, "h2", path, positive=True),
                           f * _num(spec, "angle", path, 0.0))
    if kind == "sizes":
        texts = {k: _expression(spec, k, path, "0" if k == "angle" else _MISSING)
                 for k in ("h1", "h2", "angle")}
        f = _angle_units(spec, path)
        if f != 1.0:
            texts["angle"] = f"({texts['angle']}) * pi / 180"
        for key in ("h1", "h2", "angle"):
            try:
                compile_expression(texts[key])  # compile each alone to name the failing key
            except ExpressionError as exc:
                raise ExpressionError(f"{path}.{key}: {exc}") from None
        return am.from_expressions(texts["h1"], texts["h2"], texts["angle"])
    if kind == "boundary_layer":
        refs = _get(spec, "curves", path)
        if not isinstance(refs, (list, tuple)) or not refs:
            raise CaseError(f"{path}.curves", "must be a non-empty list of curve indices or ids")
        chosen = []
        for k, ref in enumerate(refs):
            where = f"{path}.curves[{k}]"
            if isinstance(ref, str):
                if ref not in ids:
                    raise CaseError(where, f"no curve has id {ref!r}")
                chosen.append(curves[ids[ref]])
            elif isinstance(ref, int) and not isinstance(ref, bool) and 0 <= ref < len(curves):
                chosen.append(curves[ref])
            else:
                raise CaseError(where, f"must be a curve index 0..{len(curves) - 1} or an id, got {json.dumps(ref)}")
        return am.boundary_layer(chosen, _num(spec, "h_normal", path, positive=True),
                                 _num(spec, "h_tangent", path, positive=True),
                                 _num(spec, "growth", path, 1.2, minimum=1.0),
                                 thickness=_num(spec, "thickness", path, minimum=0.0) if "thickness" in spec else None)
    parts = _get(spec, "metrics", path)
    if not isinstance(parts, (list, tuple)) or len(parts) < 2:
        raise CaseError(f"{path}.metrics", "must be a list of at least two metric objects")
    return am.intersect(*(_metric(p, f"{path}.metrics[{k}]", curves, ids) for k, p in enumerate(parts)))


def _metric_at(spec: Any, path: str, curves: List, ids: Dict[str, int]) -> am.Metric:
    """:func:`_metric` with MetricErrors from the builders prefixed by ``path``."""
    try:
        return _metric(spec, path, curves, ids)
    except MetricError as exc:
        if str(exc).startswith(path):
            raise
        raise MetricError(f"{path}: {exc}", point=exc.point) from None


# ----------------------------------------------------------------------------- options
def _options(spec: Any) -> Dict[str, Any]:
    _obj(spec, "options", ("min_angle", "gradation", "max_sites"))
    out: Dict[str, Any] = {}
    if "min_angle" in spec:
        angle = _num(spec, "min_angle", "options", positive=True)
        if angle >= 60.0:
            raise CaseError("options.min_angle", f"must be below 60 degrees, got {angle:g}")
        out["min_angle"] = angle
    if "gradation" in spec:
        out["gradation"] = None if spec["gradation"] is None else _num(spec, "gradation", "options",
                                                                       minimum=1.0)
    if "max_sites" in spec:
        out["max_sites"] = None if spec["max_sites"] is None else _int(spec, "max_sites", "options", 1)
    return out


def read_document(path_or_dict: Union[str, os.PathLike, Mapping]) -> Mapping:
    """The JSON document as a mapping (read from a file when given a path)."""
    if isinstance(path_or_dict, Mapping):
        return path_or_dict
    path = os.fspath(path_or_dict)
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except json.JSONDecodeError as exc:
        raise CaseError("", f"{path}: invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}") from None
    except OSError as exc:
        raise CaseError("", f"{path}: cannot read ({exc.strerror or exc})") from None


def load_case(path_or_dict: Union[str, os.PathLike, Mapping]) -> Tuple[Domain, am.Metric, Dict[str, Any]]:
    """Read a case: ``(domain, metric, options)``.

    ``options`` holds only the keys the document sets (``min_angle`` in degrees,
    ``gradation`` (None: off), ``max_sites``); the caller supplies the defaults.
    """
    doc = _obj(read_document(path_or_dict), "", ("curves", "points", "metric", "options"))
    curves, ids = _curves(_get(doc, "curves", ""))
    points = _points(doc.get("points", []), "points")
    metric = _metric_at(_get(doc, "metric", ""), "metric", curves, ids)
    options = _options(doc.get("options", {}))
    domain = Domain(curves, points)
    return domain, metric, options
