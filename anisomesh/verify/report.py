"""The verifier's result: :class:`Report` of :class:`Failure` records and figures.

Kept apart from the checks so that a caller (CLI, bench, FreeCAD) can read a report without
importing them; ``Report.add``/``add_many`` cap what is stored per check (``MAX_STORED``) and
count everything.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

#: failures stored per check name (all are counted)
MAX_STORED = 20


@dataclass
class Failure:
    """One failed check: ``check`` name, what is wrong, where (x, y) and which ids."""

    check: str
    message: str
    location: Optional[Tuple[float, float]] = None
    ids: Tuple[int, ...] = ()

    def to_dict(self) -> Dict[str, Any]:
        return {"check": self.check, "message": self.message,
                "location": None if self.location is None else [float(c) for c in self.location],
                "ids": [int(i) for i in self.ids]}


@dataclass
class Report:
    """Result of :func:`verify`.

    ``failures`` holds at most ``MAX_STORED`` failures per check name, ``counts`` the number
    of all failures per check name, ``figures`` the measured figures (JSON-able values).
    """

    failures: List[Failure] = field(default_factory=list)
    counts: Dict[str, int] = field(default_factory=dict)
    figures: Dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.counts

    def add(self, check: str, message: str, location: Any = None, ids: Sequence[int] = ()) -> None:
        """Count a failure; store it when fewer than ``MAX_STORED`` of its check are stored."""
        n = self.counts.get(check, 0)
        self.counts[check] = n + 1
        if n < MAX_STORED:
            loc = None if location is None else (float(location[0]), float(location[1]))
            self.failures.append(Failure(check, message, loc, tuple(int(i) for i in ids)))

    def add_many(self, check: str, mask: np.ndarray, message: Callable[[int], str],
                 location: Callable[[int], Any], ids: Callable[[int], Sequence[int]]) -> None:
        """Count every True of ``mask``; build messages only for the stored ones."""
        idx = np.flatnonzero(mask)
        if not len(idx):
            return
        n = self.counts.get(check, 0)
        for i in idx[:max(0, MAX_STORED - n)]:
            self.add(check, message(int(i)), location(int(i)), ids(int(i)))
        self.counts[check] = n + len(idx)

    def checks_failed(self) -> List[str]:
        return sorted(self.counts)

    def to_dict(self) -> Dict[str, Any]:
        return {"ok": self.ok, "counts": dict(self.counts),
                "failures": [f.to_dict() for f in self.failures],
                "figures": jsonable(self.figures)}

    def __str__(self) -> str:
        f = self.figures
        lines = [f"anisomesh.verify: {'OK' if self.ok else 'FAILED'} -- "
                 f"{f.get('triangles', '?')} triangles, {f.get('points', '?')} points"]
        for key, label in (("angle_min", "metric angle min"), ("angle_p1", "p1"), ("angle_mean", "mean")):
            if f.get(key) is not None:
                lines.append(f"  {label:>18}: {f[key]:.3f} deg")
        if f.get("centroid_angle_min") is not None:
            lines.append(f"  centroid-metric min angle: {f['centroid_angle_min']:.3f} deg")
        if f.get("edge_length_mean") is not None:
            lines.append(f"  metric edge length: mean {f['edge_length_mean']:.3f}, p5 "
                         f"{f['edge_length_p5']:.3f}, p95 {f['edge_length_p95']:.3f}, in [1/sqrt2, sqrt2] "
                         f"{100 * f['edge_length_share']:.1f}%")
        if f.get("tau_max") is not None:
            lines.append(f"  max relative distortion over edges: {f['tau_max']:.4f}")
        if f.get("exempt") is not None:
            lines.append(f"  exempt triangles (small input angles): {f['exempt']}")
        times = ", ".join(f"{k[5:-2]} {v:.2f}s" for k, v in f.items() if k.startswith("time_"))
        if times:
            lines.append(f"  time: {times}")
        for check in self.checks_failed():
            lines.append(f"  FAIL {check}: {self.counts[check]}")
            for fl in [x for x in self.failures if x.check == check][:3]:
                where = "" if fl.location is None else f" at ({fl.location[0]:.6g}, {fl.location[1]:.6g})"
                lines.append(f"      {fl.message}{where}")
        return "\n".join(lines)


def ids_tuple(x: Any) -> Tuple[int, ...]:
    """Ids as a tuple of Python ints (readable in messages)."""
    return tuple(int(i) for i in np.ravel(x))


def jsonable(x: Any) -> Any:
    """``x`` with numpy scalars and arrays turned into Python values; non-finite floats None."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer, int)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if x is None or isinstance(x, str):
        return x
    return str(x)
