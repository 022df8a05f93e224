"""The benchmark cases: the reference cases, ``shock_fine``, a scale series, the Hessian study.

Every case is ``(domain, raw metric)``; the metric every mesher is measured against (and the
peers are given) is the raw metric graded with ``beta = GRADATION`` (anisomesh's default, 1.3)
(``anisomesh.metric.graded``),
the field ``anisomesh.generate(..., gradation=GRADATION)`` meshes; its expected count
(``anisomesh.metric.expected_count``) is the count to compare with.

- reference cases: ``anisomesh.examples.CASES`` (shock, boundary_layer_hole, curves,
  uniform_iso) and ``shock_fine`` = ``shock(scale=10)``;
- scale series ``scale_10k``/``scale_100k``/``scale_1m``: ``shock`` with its sizes divided so
  that the expected count is about 10k, 100k, 1M triangles;
- ``interp_<function>``: the unit square with the interpolation metric of an analytic
  function (``bench.interp``) at a fixed expected count (``INTERP_COUNT``), or at ``N`` for
  ``interp_<function>@N`` (the accuracy study, ``bench.accuracy``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np

from anisomesh.engine import DEFAULT_GRADATION

REFERENCE = ["shock", "boundary_layer_hole", "curves", "uniform_iso", "shock_fine"]
SCALE = {"scale_10k": 1e4, "scale_100k": 1e5, "scale_1m": 1e6}
INTERP = ["interp_atan_front", "interp_exp_layer", "interp_tanh_front"]
INTERP_COUNT = {"quick": 1500, "full": 6000}
#: every mesher gets the same field: the case's metric graded as anisomesh grades by default
GRADATION = DEFAULT_GRADATION


@dataclass
class Case:
    name: str
    domain: object
    raw_metric: object
    metric: object
    expected: float
    meta: Dict[str, object] = field(default_factory=dict)


def _unit_square():
    from anisomesh.geometry import Domain, Segment

    c = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    return Domain([Segment(c[i], c[(i + 1) % 4]) for i in range(4)])


def shock_scale(target: float) -> float:
    """Size divisor of ``shock`` whose graded metric asks for about ``target`` triangles.

    The count does not grow as scale^2 (the graded layer thickens relative to the sizes), so
    the divisor is found by secant steps on log(count) against log(scale), from scales 1 and 10.
    """
    from anisomesh import examples, metric as mt

    def count(s: float) -> float:
        dom, raw = examples.shock(scale=s)
        return float(mt.expected_count(mt.graded(raw, GRADATION, dom.bbox), dom))

    pts = [(0.0, np.log(count(1.0))), (np.log(10.0), np.log(count(10.0)))]
    for _ in range(3):
        (x0, y0), (x1, y1) = pts[-2], pts[-1]
        x = x1 + (np.log(target) - y1) * (x1 - x0) / (y1 - y0)
        pts.append((x, np.log(count(float(np.exp(x))))))
        if abs(pts[-1][1] - np.log(target)) < 0.03:
            break
    return float(np.exp(pts[-1][0]))


def build(name: str, quick: bool = False, scale: Optional[float] = None) -> Case:
    """Build case ``name`` (deterministic: the worker and the parent build the same case).

    ``scale`` is the size divisor of a scale-series case (computed by :func:`shock_scale` when
    not given; the parent passes its value to the workers so that it is computed once).
    """
    from anisomesh import examples, metric as mt

    meta: Dict[str, object] = {}
    if name == "shock_fine":
        domain, raw = examples.shock(scale=10)
    elif name in SCALE:
        s = scale if scale is not None else shock_scale(SCALE[name])
        domain, raw = examples.shock(scale=s)
        meta["scale"] = s
    elif name.startswith("interp_"):
        from .interp import hessian_metric

        function, _, at = name[len("interp_"):].partition("@")
        count = int(at) if at else INTERP_COUNT["quick" if quick else "full"]
        domain, raw = _unit_square(), hessian_metric(function, count)
        meta.update(function=raw.fn.describe, target_count=count)
    else:
        domain, raw = examples.CASES[name]()
    # the field generate meshes for (mesh.metric): conformed to the curves, graded, bounded
    # along its long directions
    graded = mt.grade_for_domain(mt.conform_to_curves(raw, domain.curves, GRADATION), GRADATION, domain,
                                 input_metric=raw)
    return Case(name, domain, raw, graded, float(mt.expected_count(graded, domain)), meta)


def case_list(quick: bool, scale: bool) -> List[str]:
    """Cases of a run: quick = two small cases and one Hessian case; full = all but the 1M case,
    which ``scale`` adds."""
    if quick:
        return ["curves", "uniform_iso", "interp_tanh_front"]
    out = REFERENCE + ["scale_10k", "scale_100k"] + INTERP
    return out + (["scale_1m"] if scale else [])
