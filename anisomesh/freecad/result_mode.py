"""Size mode "Result" of the mesh object: a metric derived from a FEM result, stored with it.

The properties of :data:`RESULT_PROPERTIES` (group "Result") link the ``Fem::FemResultObject``
and say how to derive the metric: the field (:mod:`anisomesh.freecad.result_field`), the number
of nodes asked for, the Lp norm, size bounds and the anisotropy cap.  :func:`derive_result_metric`
reads the result, calls :func:`anisomesh.metric.from_field` and stores the metric
(``NodalMetric.to_dict()`` as JSON) in the hidden ``ResultMetric`` string, together with the
settings it was derived with.  Recompute meshes with that stored metric, so saving, reopening
and recomputing reproduce the adapted mesh bit for bit after the solver's results are purged;
it derives again only when the field, target, norm, bounds, cap or element order have changed
since (and then needs the linked result).  The stored metric is the *base* of the mesh: the
object's curvature sizes, mesh regions and boundary layer are intersected with it on every
recompute, so a mesh adapted to a result keeps them (see :mod:`anisomesh.freecad.settings`);
``TargetNodes`` counts the nodes of the derived metric alone, and local sizes add theirs.

Why an ``App::PropertyString`` holding JSON: it is written inline into the document's XML and
read back unchanged by FreeCAD 0.20 and 1.x alike, with no file to manage (an
``App::PropertyFileIncluded`` needs a file on disk to assign and lives in the document's
transient folder); JSON writes floats by ``repr``, which reads back to the same bits.
This module only reads and sets attributes (no FreeCAD import), like :mod:`.settings`.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from typing import Any, Optional

from ..errors import MetricError
from ..metric.solution import PEAK_POWER
from .result_field import DEFAULT_FIELD, read_result_field

#: (property type, name, group, tooltip) of the Result size mode's properties.
RESULT_PROPERTIES = (
    ("App::PropertyLink", "ResultObject", "Result", "FEM result (Fem::FemResultObject) the metric is derived from"),
    ("App::PropertyString", "ResultField", "Result",
     "Field of the result: vonMises, PrincipalMax, DisplacementLengths, DisplacementX/Y/Z, any nodal "
     "list of the result, or an expression of them; ';' separates several (metrics intersected)"),
    ("App::PropertyInteger", "TargetNodes", "Result", "Number of mesh nodes the derived metric asks for"),
    ("App::PropertyFloat", "ResultNorm", "Result", "p of the Lp norm the metric minimises the interpolation error in"),
    ("App::PropertyLength", "HMin", "Result", "Smallest element size of the derived metric (0: no bound)"),
    ("App::PropertyLength", "HMax", "Result", "Largest element size of the derived metric (0: no bound)"),
    ("App::PropertyFloat", "MaxAnisotropy", "Result", "Largest ratio of element sizes (0: from_field's default)"),
    ("App::PropertyFloat", "PeakWeight", "Result",
     "Goal: the error is weighted by (|field| / its peak)^PeakWeight, so nodes gather where the field is "
     "near its peak (a peak stress); 0: the whole field alike"),
    ("App::PropertyString", "ResultMetric", "Result",
     "The derived metric and what it was derived with, as JSON (read-only; kept when results are purged)"),
)
#: JSON format tag of ``ResultMetric``
FORMAT = "anisomesh.result_metric/1"


@dataclass(frozen=True)
class ResultSizing:
    """How a metric is derived from a result.

    field: see :mod:`anisomesh.freecad.result_field`; target_nodes: nodes of the mesh asked
    for (converted to triangles by the element order, :func:`target_triangles`); norm: p of
    the Lp norm; h_min, h_max: size bounds in mm (0: none); max_ratio: anisotropy cap
    (0: from_field's default); peak_weight: the power of
    :func:`anisomesh.metric.peak_weights` (0: no goal weights; documents saved before it
    existed read 0, so their metrics stay as derived).
    """

    field: str = DEFAULT_FIELD
    target_nodes: int = 2000
    norm: float = 2.0
    h_min: float = 0.0
    h_max: float = 0.0
    max_ratio: float = 0.0
    peak_weight: float = PEAK_POWER

    def __post_init__(self) -> None:
        if int(self.target_nodes) < 10:
            raise MetricError(f"target nodes must be at least 10, got {self.target_nodes}")
        if not float(self.norm) > 0.0:
            raise MetricError(f"the norm p must be > 0, got {self.norm}")
        if self.h_min < 0 or self.h_max < 0 or (self.h_min and self.h_max and self.h_min > self.h_max):
            raise MetricError(f"size bounds must satisfy 0 <= HMin <= HMax, got {self.h_min}, {self.h_max}")
        if not 0.0 <= float(self.peak_weight) < float("inf"):
            raise MetricError(f"the peak weight must be a finite number >= 0, got {self.peak_weight}")
        if self.max_ratio and self.max_ratio < 1.0:
            raise MetricError(f"the anisotropy cap must be >= 1 (0: default), got {self.max_ratio}")


def target_triangles(target_nodes: int, order: int) -> int:
    """Triangles of a mesh of about ``target_nodes`` nodes: a tria6 mesh has about two nodes
    per triangle (corners and mid-side nodes), a tria3 mesh about half a node."""
    return max(1, int(round(target_nodes / 2.0 if order == 2 else 2.0 * target_nodes)))


def derive_metric(result, placement, sizing: ResultSizing, order: int):
    """The ``NodalMetric`` of ``sizing.field`` of ``result`` in the sketch plane of
    ``placement``, asking for ``sizing.target_nodes`` nodes of element order ``order``."""
    from ..metric import from_field, peak_weights

    field = read_result_field(result, placement, sizing.field)
    values = field.values[:, 0] if field.values.shape[1] == 1 else field.values
    weights = peak_weights(field.values, float(sizing.peak_weight)) if sizing.peak_weight else None
    return from_field(field.points, field.triangles, values,
                      target=target_triangles(sizing.target_nodes, order), norm=float(sizing.norm),
                      h_min=sizing.h_min or None, h_max=sizing.h_max or None,
                      max_ratio=sizing.max_ratio or None, weights=weights)


def sizing_from(obj: Any) -> ResultSizing:
    """The :class:`ResultSizing` in the properties of the mesh object ``obj``."""
    return ResultSizing(field=str(obj.ResultField), target_nodes=int(obj.TargetNodes),
                        norm=float(obj.ResultNorm), h_min=float(getattr(obj.HMin, "Value", obj.HMin)),
                        h_max=float(getattr(obj.HMax, "Value", obj.HMax)),
                        max_ratio=float(obj.MaxAnisotropy), peak_weight=float(obj.PeakWeight))


def apply_sizing(obj: Any, sizing: ResultSizing) -> None:
    """Write ``sizing`` into the properties of the mesh object ``obj``."""
    obj.ResultField = sizing.field
    obj.TargetNodes = int(sizing.target_nodes)
    obj.ResultNorm = float(sizing.norm)
    obj.HMin = float(sizing.h_min)
    obj.HMax = float(sizing.h_max)
    obj.MaxAnisotropy = float(sizing.max_ratio)
    obj.PeakWeight = float(sizing.peak_weight)


def _order(obj: Any) -> int:
    return 2 if str(obj.ElementOrder).startswith("2") else 1


def _source(obj: Any, sizing: ResultSizing) -> dict:
    """What a stored metric was derived with; a change of any of it calls for a new derivation."""
    return dict(asdict(sizing), order=_order(obj))


def derive_result_metric(obj: Any, result=None):
    """Derive the metric of mesh object ``obj`` from ``result`` (default: its ``ResultObject``,
    which is set to ``result`` when given) with its Result properties, store it in
    ``ResultMetric`` and switch ``SizeMode`` to "Result".  Returns the ``NodalMetric``.
    Raises ResultFieldError/MetricError naming the object, the result and why."""
    if result is not None:
        obj.ResultObject = result
    result = obj.ResultObject
    if result is None:
        raise MetricError(f"{obj.Label}: no FEM result to derive the metric from (set ResultObject)")
    if obj.Sketch is None:
        raise MetricError(f"{obj.Label}: no sketch (set the Sketch property)")
    sizing = sizing_from(obj)
    metric = derive_metric(result, obj.Sketch.getGlobalPlacement(), sizing, _order(obj))
    obj.ResultMetric = json.dumps({"format": FORMAT, "result": result.Label,
                                   "source": _source(obj, sizing), "metric": metric.to_dict()},
                                  separators=(",", ":"))
    obj.SizeMode = "Result"
    return metric


def stored_metric(obj: Any):
    """The ``NodalMetric`` stored in ``obj.ResultMetric`` and the source dict it was derived
    with, or (None, None) when none is stored."""
    from ..metric import NodalMetric

    text = str(getattr(obj, "ResultMetric", "") or "")
    if not text:
        return None, None
    try:
        data = json.loads(text)
        if data.get("format") != FORMAT:
            raise ValueError(f"format {data.get('format')!r}, expected {FORMAT!r}")
        return NodalMetric.from_dict(data["metric"]), data["source"]
    except (ValueError, KeyError, TypeError) as exc:
        raise MetricError(f"{obj.Label}: the stored result metric cannot be read ({exc})") from None


def metric_of(obj: Any) -> Optional[Any]:
    """The base metric of the mesh object ``obj`` in size mode "Result" (None in the other
    modes): the stored one while the settings it was derived with are unchanged, else one
    derived anew from ``ResultObject``.  It replaces the base sizes (H1, H2, Angle or the
    expressions); the object's local sizes (curvature, mesh regions, boundary layer) are
    intersected with it when meshing (:meth:`~anisomesh.freecad.settings.MeshSettings.metric`),
    and they are not part of what is stored: they follow the sketch and the object as they are."""
    if str(obj.SizeMode) != "Result":
        return None
    metric, source = stored_metric(obj)
    if metric is not None and dict({"peak_weight": 0.0}, **source) == _source(obj, sizing_from(obj)):
        return metric
    if obj.ResultObject is None:
        why = ("no metric is stored" if metric is None else
               "the Result settings changed since the stored metric was derived")
        raise MetricError(f"{obj.Label}: size mode Result: {why} and no FEM result is linked "
                          f"(ResultObject) to derive one from; solve the analysis and link its result")
    return derive_result_metric(obj)
