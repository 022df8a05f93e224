"""Seeded adversarial cases of the reliability campaign (issue 12).

``draw(seed)`` returns one :class:`Case`, a pure function of the integer ``seed``: its
category is ``CATEGORIES[seed % len(CATEGORIES)]`` (so consecutive seeds cover every category
evenly) and everything else comes from ``numpy.random.default_rng(seed)``.  A case holds
JSON-serialisable *specs* (curves as ``("seg", p0, p1)`` ... tuples, the metric as a dict,
the options), not built objects: building is part of what is tested, since invalid input may
be refused by ``Domain``, by a metric builder or by ``generate``, and the campaign wants each
refusal to be a specific :mod:`anisomesh.errors` class (``Case.expect``).

Valid geometry is drawn in unit coordinates (a domain about 2 across) and checked with
shapely on densely sampled curves (simple rings, holes and islands apart by a margin,
internal curves and points inside the meshed region), then mapped by ``scale`` and
``offset``; metric sizes follow the same scale.  Sizes are chosen from a target triangle
count (a few hundred to a few thousand) so that every valid case is the size the issue asks
for.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
from shapely.geometry import LineString, Point, Polygon

Spec = Tuple[Any, ...]
TAU = 2.0 * math.pi
#: metric area of one unit triangle (an equilateral triangle of unit side)
UNIT_TRIANGLE = math.sqrt(3.0) / 4.0

CATEGORIES: Tuple[str, ...] = (
    "polygon", "curves", "holes_islands", "internal", "small_angles", "sliver",
    "anisotropy", "rotating", "front", "boundary_layer", "expression", "scale",
    "budget", "bad_metric", "bad_options", "bad_geometry",
)


@dataclass
class Case:
    """One campaign case: what to build, how to mesh it, and what must happen.

    ``expect`` is None for a valid input (it must mesh and verify within the budgets) or the
    name of the :mod:`anisomesh.errors` class it must raise.  ``ratio`` is the largest
    anisotropy the case's metric is drawn with (the count limit is 3x above 100:1).
    """

    seed: int
    category: str
    curves: List[Spec]
    points: List[Tuple[float, float]] = field(default_factory=list)
    metric: Dict[str, Any] = field(default_factory=dict)
    options: Dict[str, Any] = field(default_factory=dict)
    domain_options: Dict[str, Any] = field(default_factory=dict)
    expect: Optional[str] = None
    ratio: float = 1.0
    scale: float = 1.0
    offset: Tuple[float, float] = (0.0, 0.0)
    note: str = ""

    def describe(self) -> Dict[str, Any]:
        """A short JSON summary: curve kinds, counts, metric kind and parameters, options."""
        kinds: Dict[str, int] = {}
        for c in self.curves:
            kinds[c[0]] = kinds.get(c[0], 0) + 1
        metric = {k: v for k, v in self.metric.items() if k not in ("curves",)}
        return {"seed": self.seed, "category": self.category, "expect": self.expect,
                "note": self.note, "curves": kinds, "n_points": len(self.points),
                "metric": metric, "options": {k: repr(v) for k, v in self.options.items()},
                "domain_options": {k: repr(v) for k, v in self.domain_options.items()},
                "ratio": self.ratio, "scale": self.scale}


# ---------------------------------------------------------------------------------------
# curve specs: construction and sampling


def make_curve(spec: Spec):
    """The anisomesh curve of a spec (may raise an anisomesh error: that is tested too)."""
    from anisomesh.geometry import BSpline, Bezier, CircularArc, EllipticalArc, Segment
    kind, args = spec[0], spec[1:]
    if kind == "seg":
        return Segment(*args)
    if kind == "arc":
        return CircularArc(*args)
    if kind == "ell":
        return EllipticalArc(*args)
    if kind == "bez":
        return Bezier(*args)
    if kind == "bsp":
        ctrl, knots, degree, weights = args
        return BSpline(ctrl, knots, degree, weights=weights)
    raise ValueError(f"unknown curve kind {kind!r}")


def sample(spec: Spec, n: int = 48) -> np.ndarray:
    """``n`` points along the curve of ``spec``, from its start to its end."""
    c = make_curve(spec)
    return np.asarray(c.point(np.linspace(c.t0, c.t1, n)), dtype=float)


def _chain(specs: Sequence[Spec], n: int = 48) -> np.ndarray:
    """Points along curves that follow each other end to start in either direction."""
    out: List[np.ndarray] = []
    for s in specs:
        xy = sample(s, n)
        if out:
            end = out[-1][-1]
            if np.hypot(*(xy[-1] - end)) < np.hypot(*(xy[0] - end)):
                xy = xy[::-1]
            xy = xy[1:]
        elif len(specs) > 1:   # orient the first piece towards the second
            nxt = sample(specs[1], 3)
            d_end = min(np.hypot(*(xy[-1] - nxt[0])), np.hypot(*(xy[-1] - nxt[-1])))
            d_start = min(np.hypot(*(xy[0] - nxt[0])), np.hypot(*(xy[0] - nxt[-1])))
            if d_start < d_end:
                xy = xy[::-1]
        out.append(xy)
    return np.vstack(out)


def ring_polygon(specs: Sequence[Spec]) -> Polygon:
    """The shapely polygon bounded by a closed chain of curve specs (repeated points
    dropped: GEOS's overlay chokes on zero-length edges)."""
    xy = _chain(specs)
    step = np.hypot(*np.diff(xy, axis=0).T)
    xy = xy[np.concatenate([[True], step > 1e-12 * (1.0 + np.abs(xy).max())])]
    if len(xy) > 1 and np.hypot(*(xy[-1] - xy[0])) <= 1e-12 * (1.0 + np.abs(xy).max()):
        xy = xy[:-1]
    return Polygon(xy)


def _v(p) -> List[float]:
    return [float(p[0]), float(p[1])]


def _left(u: np.ndarray) -> np.ndarray:
    return np.array([-u[1], u[0]])


def arc_spec(P, Q, k: float) -> Spec:
    """Circular arc from P to Q bulging to the right of P->Q with sagitta ``k * |PQ| / 2``
    (0 < k <= 1: up to a half circle)."""
    P, Q = np.asarray(P, float), np.asarray(Q, float)
    L = float(np.hypot(*(Q - P)))
    s = k * L / 2.0
    R = (L * L / 4.0 + s * s) / (2.0 * s)
    u = (Q - P) / L
    c = 0.5 * (P + Q) + _left(u) * (R - s)
    a0 = math.atan2(P[1] - c[1], P[0] - c[0])
    return ("arc", _v(c), R, a0, a0 + 2.0 * math.asin(min(1.0, L / (2.0 * R))))


def ellipse_spec(P, Q, k: float, delta: float = 0.5) -> Spec:
    """Elliptical arc from P to Q bulging right of P->Q by ``k * |PQ| / 2``: the part
    ``t in [pi + delta, 2 pi - delta]`` of an ellipse whose axis ``a`` runs along the chord
    (``delta > 0`` keeps the end tangents off the chord's normal, so that two adjacent arcs
    bulging inward do not cross at their shared vertex)."""
    P, Q = np.asarray(P, float), np.asarray(Q, float)
    L = float(np.hypot(*(Q - P)))
    u = (Q - P) / L
    rot = math.atan2(u[1], u[0])
    a = L / (2.0 * math.cos(delta))
    b = k * L / (2.0 * (1.0 - math.sin(delta)))
    c = 0.5 * (P + Q) + _left(u) * b * math.sin(delta)
    return ("ell", _v(c), a, b, rot, math.pi + delta, TAU - delta)


def bezier_spec(rng: np.random.Generator, P, Q, k: float) -> Spec:
    """Bezier of degree 2-5 from P to Q, interior control points offset across the chord
    by up to ``k * |PQ|`` (either side)."""
    P, Q = np.asarray(P, float), np.asarray(Q, float)
    deg = int(rng.integers(2, 6))
    n = _left((Q - P))
    ctrl = [P]
    for i in range(1, deg):
        ctrl.append(P + (Q - P) * i / deg + n * k * rng.uniform(-1.0, 1.0))
    ctrl.append(Q)
    return ("bez", [_v(p) for p in ctrl])


def bspline_spec(rng: np.random.Generator, P, Q, k: float) -> Spec:
    """Clamped B-spline (degree 2-3, 1-4 interior knots, rational half of the time) from P to
    Q, control points offset across the chord by up to ``k * |PQ|``."""
    P, Q = np.asarray(P, float), np.asarray(Q, float)
    deg = int(rng.integers(2, 4))
    n_ctrl = deg + 1 + int(rng.integers(1, 5))
    n = _left(Q - P)
    ctrl = [P + (Q - P) * i / (n_ctrl - 1) + (n * k * rng.uniform(-1.0, 1.0) if 0 < i < n_ctrl - 1 else 0.0)
            for i in range(n_ctrl)]
    inner = np.sort(rng.uniform(0.1, 0.9, n_ctrl - deg - 1))
    knots = [0.0] * (deg + 1) + [float(x) for x in inner] + [1.0] * (deg + 1)
    weights = [float(w) for w in rng.uniform(0.5, 2.0, n_ctrl)] if rng.random() < 0.5 else None
    return ("bsp", [_v(p) for p in ctrl], knots, deg, weights)


def edge_spec(rng: np.random.Generator, kind: str, P, Q, k: float) -> Spec:
    """A curve of ``kind`` from P to Q ("seg", "arc", "ell", "bez", "bsp"); arcs and half
    ellipses bulge outward of a counter-clockwise ring, or inward half of the time."""
    if kind == "seg":
        return ("seg", _v(P), _v(Q))
    inward = rng.random() < 0.5
    if kind in ("arc", "ell"):
        if kind == "arc":
            return arc_spec(Q, P, k) if inward else arc_spec(P, Q, k)
        delta = float(rng.uniform(0.25, 0.8))
        return ellipse_spec(Q, P, k, delta) if inward else ellipse_spec(P, Q, k, delta)
    if kind == "bez":
        return bezier_spec(rng, P, Q, k)
    return bspline_spec(rng, P, Q, k)


# ---------------------------------------------------------------------------------------
# valid geometry


def star_vertices(rng: np.random.Generator, n: int, r_lo: float = 0.55, r_hi: float = 1.0,
                  center=(0.0, 0.0), radius: float = 1.0) -> np.ndarray:
    """A random counter-clockwise star-shaped polygon (simple by construction)."""
    gaps = rng.uniform(0.4, 1.0, n)
    ang = np.cumsum(gaps) / gaps.sum() * TAU + rng.uniform(0, TAU)
    r = radius * rng.uniform(r_lo, r_hi, n)
    return np.column_stack([center[0] + r * np.cos(ang), center[1] + r * np.sin(ang)])


def _clear(specs: Sequence[Spec], margin: float, min_angle: float = 0.15) -> bool:
    """Whether a closed chain is a valid simple ring (shapely, 128 samples a curve) whose
    non-adjacent curves stay ``margin`` apart and whose corners are above ``min_angle``
    radians inside and out (no near-touching or cusp that would make a feature far below
    the sizes, or a crossing next to a vertex that sampling misses)."""
    n_s = 128
    try:
        xy = _chain(specs, n_s)[:-1]
        poly = Polygon(xy)
    except Exception:
        return False
    if not poly.is_valid or poly.area <= 0:
        return False
    if not poly.exterior.is_ccw:
        xy = xy[::-1]
    m = len(xy)
    for k in range(len(specs)):
        i = k * (n_s - 1) % m
        a, b = xy[(i - 2) % m] - xy[i], xy[(i + 2) % m] - xy[i]
        ang = math.atan2(b[0] * a[1] - b[1] * a[0], b[0] * a[0] + b[1] * a[1]) % TAU
        if ang < min_angle or ang > TAU - min_angle:
            return False
    lines = [LineString(sample(s, 32)) for s in specs]
    n = len(lines)
    for i in range(n):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue
            if lines[i].distance(lines[j]) < margin:
                return False
    return True


def curved_ring(rng: np.random.Generator, verts: np.ndarray, kinds: Sequence[str],
                margin: float = 0.04) -> List[Spec]:
    """Closed chain through ``verts`` whose edges are drawn from ``kinds``; a curved edge
    that makes the ring invalid (shapely) is flattened, then made a segment."""
    n = len(verts)
    specs: List[Spec] = []
    for i in range(n):
        P, Q = verts[i], verts[(i + 1) % n]
        kind = str(rng.choice(list(kinds)))
        k = float(rng.uniform(0.15, 0.6))
        specs.append(edge_spec(rng, kind, P, Q, k))
    for _ in range(4):
        if _clear(specs, margin):
            return specs
        for i, s in enumerate(specs):    # flatten every curved edge a bit, then retry
            if s[0] != "seg":
                P, Q = verts[i], verts[(i + 1) % n]
                specs[i] = edge_spec(rng, s[0], P, Q, float(rng.uniform(0.05, 0.2)))
    return [("seg", _v(verts[i]), _v(verts[(i + 1) % n])) for i in range(n)]


ALL_KINDS = ("seg", "arc", "ell", "bez", "bsp")


def closed_shape(rng: np.random.Generator, center, radius: float) -> List[Spec]:
    """A small closed loop: full circle, full ellipse, or a curved polygon."""
    pick = rng.random()
    c = _v(center)
    if pick < 0.35:
        return [("arc", c, radius, float(rng.uniform(0, TAU)), 0.0)]  # end set below
    if pick < 0.6:
        b = radius * float(rng.uniform(0.4, 1.0))
        return [("ell", c, radius, b, float(rng.uniform(0, math.pi)), 0.0, TAU)]
    verts = star_vertices(rng, int(rng.integers(3, 7)), 0.7, 1.0, center, radius)
    return curved_ring(rng, verts, ALL_KINDS, margin=0.1 * radius)


def _fix_circle(specs: List[Spec]) -> List[Spec]:
    """Full circles are drawn as ``(arc, c, r, start, 0)``: the end is start + 2 pi."""
    out = []
    for s in specs:
        if s[0] == "arc" and s[4] == 0.0 and len(s) == 5:
            s = ("arc", s[1], s[2], s[3], s[3] + TAU)
        out.append(s)
    return out


@dataclass
class Geometry:
    """Valid geometry in unit coordinates and the shapely region it bounds (for placing
    metric features; ``region`` is the meshed area, islands included)."""

    curves: List[Spec]
    points: List[Tuple[float, float]]
    region: Any
    outer: List[Spec]


def _free(region, margin: float):
    return region.buffer(-margin)


def _random_point_in(rng: np.random.Generator, poly, tries: int = 200) -> Optional[np.ndarray]:
    if poly.is_empty:
        return None
    x0, y0, x1, y1 = poly.bounds
    for _ in range(tries):
        p = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
        if poly.contains(Point(p)):
            return p
    return None


def geometry(rng: np.random.Generator, kinds: Sequence[str] = ALL_KINDS, n_holes: int = 0,
             n_islands: int = 0, n_internal: int = 0, n_points: int = 0,
             n_vertices: Optional[int] = None, margin: float = 0.08) -> Geometry:
    """A random valid domain: a curved star polygon with holes, islands in some holes,
    internal open curves and isolated points, each ``margin`` clear of the others."""
    n = int(n_vertices if n_vertices is not None else rng.integers(3, 13))
    outer = curved_ring(rng, star_vertices(rng, n), kinds)
    outer_poly = ring_polygon(outer)
    curves: List[Spec] = list(outer)
    region = outer_poly
    used = []                         # buffered obstacles (holes, internal curves)
    holes: List[Tuple[np.ndarray, float]] = []
    for _ in range(n_holes):
        for _try in range(30):
            c = _random_point_in(rng, _free(outer_poly, 0.2))
            if c is None:
                break
            r = float(rng.uniform(0.08, 0.25))
            shape = _fix_circle(closed_shape(rng, c, r))
            poly = ring_polygon(shape)
            if not poly.is_valid:
                continue
            if not _free(outer_poly, margin).contains(poly.buffer(margin)):
                continue
            if any(poly.buffer(margin).intersects(u) for u in used):
                continue
            curves += shape
            used.append(poly)
            region = region.difference(poly)
            holes.append((c, r))
            break
    for c, r in holes[:n_islands]:    # an island: a smaller loop inside a hole
        shape = _fix_circle([("arc", _v(c), 0.35 * r, float(rng.uniform(0, TAU)), 0.0)])
        island = ring_polygon(shape)
        if [u for u in used if u.contains(island.buffer(0.2 * r))]:
            curves += shape
            region = region.union(island)
    for _ in range(n_internal):
        for _try in range(30):
            p = _random_point_in(rng, _free(region, margin))
            if p is None:
                break
            length = float(rng.uniform(0.15, 0.5))
            d = rng.uniform(0, TAU)
            q = p + length * np.array([math.cos(d), math.sin(d)])
            kind = str(rng.choice(["seg", "seg", "arc", "bez", "bsp"]))
            spec = _fix_circle([edge_spec(rng, kind, p, q, float(rng.uniform(0.1, 0.4)))])[0]
            line = LineString(sample(spec, 32))
            if not line.is_simple or not _free(region, margin).contains(line):
                continue
            if any(line.distance(u) < margin for u in used):
                continue
            curves.append(spec)
            used.append(line)
            break
    points: List[Tuple[float, float]] = []
    for _ in range(n_points):
        p = _random_point_in(rng, _free(region, margin))
        if p is not None and all(Point(p).distance(u) > margin for u in used) \
                and all(math.hypot(p[0] - a, p[1] - b) > margin for a, b in points):
            points.append((float(p[0]), float(p[1])))
    return Geometry(curves, points, region, outer)


def transform_spec(spec: Spec, s: float, off: Sequence[float]) -> Spec:
    """``spec`` mapped by ``x -> s x + off`` (lengths times ``s``)."""
    def P(p):
        return [s * p[0] + off[0], s * p[1] + off[1]]
    kind = spec[0]
    if kind == "seg":
        return ("seg", P(spec[1]), P(spec[2]))
    if kind == "arc":
        return ("arc", P(spec[1]), s * spec[2], spec[3], spec[4])
    if kind == "ell":
        return ("ell", P(spec[1]), s * spec[2], s * spec[3], spec[4], spec[5], spec[6])
    if kind == "bez":
        return ("bez", [P(p) for p in spec[1]])
    if kind == "bsp":
        return ("bsp", [P(p) for p in spec[1]], spec[2], spec[3], spec[4])
    raise ValueError(kind)


# ---------------------------------------------------------------------------------------
# metrics (dict specs; sizes in unit coordinates, see build_metric)


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def constant_for(rng: np.random.Generator, area: float, ratio: float, target: float) -> Dict[str, Any]:
    """A constant metric of anisotropy ``ratio`` asking for about ``target`` triangles."""
    h2 = math.sqrt(area / (UNIT_TRIANGLE * target * ratio))
    return {"kind": "constant", "h1": ratio * h2, "h2": h2, "angle": float(rng.uniform(-math.pi, math.pi))}


def draw_metric(rng: np.random.Generator, kind: str, geo: Geometry, ratio: float,
                target: float) -> Dict[str, Any]:
    """A metric spec of ``kind`` over ``geo`` (about ``target`` triangles)."""
    area = geo.region.area
    if kind == "constant":
        return constant_for(rng, area, ratio, target)
    h = math.sqrt(area / (UNIT_TRIANGLE * target * ratio))      # geometric mean over ratio
    if kind == "rotating":
        return {"kind": "rotating", "h1": ratio * h, "h2": h, "omega": float(rng.uniform(0.5, 2.0) * math.pi),
                "beta": float(rng.uniform(0, math.pi))}
    if kind == "vortex":
        c = _random_point_in(rng, geo.region) if rng.random() < 0.5 else np.array([2.0, 2.0])
        return {"kind": "vortex", "h1": ratio * h, "h2": h, "center": _v(c)}
    if kind == "front":
        fine = float(rng.uniform(1.5, 4.0)) * h / math.sqrt(ratio)
        x0, y0, x1, y1 = geo.region.bounds
        if rng.random() < 0.5:
            d = float(rng.uniform(0, TAU))
            shape = {"line": [math.cos(d), math.sin(d), float(rng.uniform(-0.5, 0.5))]}
        else:
            shape = {"circle": [float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)), float(rng.uniform(0.2, 0.8))]}
        return {"kind": "front", "fine": fine, "coarse": fine * ratio, "along": float(rng.uniform(2, 6)) * fine,
                "width": float(rng.uniform(0.03, 0.2)), **shape}
    raise ValueError(kind)


def _front_distance(spec: Dict[str, Any], x: np.ndarray, y: np.ndarray):
    """Signed distance to the front and its tangent direction."""
    if "line" in spec:
        a, b, c = spec["line"]
        return a * x + b * y - c, np.full_like(x, math.atan2(a, -b))
    cx, cy, r = spec["circle"]
    return np.hypot(x - cx, y - cy) - r, np.arctan2(y - cy, x - cx) + 0.5 * math.pi


def unit_sizes(spec: Dict[str, Any]) -> Callable:
    """``fn(x, y) -> (h1, h2, angle)`` of a from_sizes metric spec, in unit coordinates."""
    kind = spec["kind"]
    if kind == "rotating":
        def fn(x, y):
            t = x * math.cos(spec["beta"]) + y * math.sin(spec["beta"])
            return spec["h1"], spec["h2"], spec["omega"] * t
    elif kind == "vortex":
        cx, cy = spec["center"]

        def fn(x, y):
            return spec["h1"], spec["h2"], np.arctan2(y - cy, x - cx) + 0.5 * math.pi
    elif kind == "front":
        def fn(x, y):
            d, tangent = _front_distance(spec, x, y)
            across = spec["fine"] + (spec["coarse"] - spec["fine"]) * np.tanh(np.abs(d) / spec["width"])
            return np.maximum(spec["along"], across), across, tangent
    elif kind == "nan_patch":
        def fn(x, y):
            h = np.full_like(x, spec["h"])
            return np.where(np.hypot(x - spec["at"][0], y - spec["at"][1]) < spec["r"], np.nan, h), h, 0.0
    elif kind == "negative":
        def fn(x, y):
            return spec["h"] * (x - spec["at"][0]), spec["h"], 0.0
    elif kind == "tiny_patch":
        def fn(x, y):
            h = np.full_like(x, spec["h"])
            near = np.hypot(x - spec["at"][0], y - spec["at"][1]) < spec["r"]
            return np.where(near, spec["tiny"], h), h, 0.0
    else:
        raise ValueError(kind)
    return fn


def build_metric(spec: Dict[str, Any], curves: Sequence, s: float = 1.0, off: Sequence[float] = (0.0, 0.0)):
    """The anisomesh metric of ``spec`` (built curves for boundary layers), mapped by
    ``x -> s x + off``: sizes in unit coordinates times ``s``."""
    from anisomesh import metric as am
    kind = spec["kind"]
    if kind == "constant":
        return am.constant(s * spec["h1"], s * spec["h2"], spec["angle"])
    if kind == "intersect":
        return am.intersect(*[build_metric(m, curves, s, off) for m in spec["parts"]])
    if kind == "boundary_layer":
        return am.boundary_layer([curves[i] for i in spec["curves"]], s * spec["h_normal"],
                                 s * spec["h_tangent"], spec["growth"])
    if kind == "expressions":
        return am.from_expressions(spec["h1"], spec["h2"], spec.get("angle", "0"))
    if kind == "raw":        # a callable (N, 2) -> (N, 2, 2) that is wrong on purpose
        return _raw_metric(spec)
    if kind == "not_callable":
        return np.eye(2)
    fn = unit_sizes(spec)

    def sizes(x, y):
        h1, h2, angle = fn((x - off[0]) / s, (y - off[1]) / s)
        return np.multiply(h1, s), np.multiply(h2, s), angle
    return am.from_sizes(sizes, label=kind)


def _raw_metric(spec: Dict[str, Any]) -> Callable:
    """Deliberately bad raw metrics: not SPD, not symmetric, wrong shape."""
    what = spec["what"]

    def metric(pts):
        pts = np.asarray(pts, dtype=float)
        n = len(pts)
        if what == "indefinite":
            return np.repeat(np.array([[1.0, 2.0], [2.0, 1.0]])[None], n, axis=0)
        if what == "shape":
            return np.ones((n, 3))
        if what == "inf":
            M = np.repeat(np.eye(2)[None] * 100.0, n, axis=0)
            M[pts[:, 0] > spec["x"], 0, 0] = np.inf
            return M
        raise ValueError(what)
    return metric


# ---------------------------------------------------------------------------------------
# categories


def _target(rng: np.random.Generator, lo: float = 200.0, hi: float = 2500.0) -> float:
    return _log_uniform(rng, lo, hi)


def _basic(rng: np.random.Generator, category: str) -> Geometry:
    if category == "polygon":
        return geometry(rng, kinds=("seg",), n_vertices=int(rng.integers(3, 31)), margin=0.03)
    if category == "curves":
        return geometry(rng, kinds=ALL_KINDS)
    if category == "holes_islands":
        n = int(rng.integers(1, 5))
        return geometry(rng, n_holes=n, n_islands=int(rng.integers(0, n + 1)))
    if category == "internal":
        return geometry(rng, n_holes=int(rng.integers(0, 2)), n_internal=int(rng.integers(1, 4)),
                        n_points=int(rng.integers(0, 4)))
    # any mix (metric categories)
    return geometry(rng, kinds=ALL_KINDS, n_holes=int(rng.integers(0, 3)), n_islands=int(rng.integers(0, 2)),
                    n_internal=int(rng.integers(0, 2)), n_points=int(rng.integers(0, 2)))


def _valid(seed: int, category: str, geo: Geometry, metric: Dict[str, Any], ratio: float, **kw) -> Case:
    return Case(seed, category, curves=geo.curves, points=geo.points, metric=metric, ratio=ratio, **kw)


def _small_angle_geometry(rng: np.random.Generator) -> Geometry:
    """A wedge of input angle 2-40 degrees at the origin, sides 1.5-2.5, closed by a curve;
    sometimes a second small angle between an internal segment and a side."""
    phi = math.radians(_log_uniform(rng, 2.0, 40.0))
    L1, L2 = float(rng.uniform(1.5, 2.5)), float(rng.uniform(1.5, 2.5))
    A, B, C = np.zeros(2), np.array([L1, 0.0]), L2 * np.array([math.cos(phi), math.sin(phi)])
    close = str(rng.choice(list(ALL_KINDS)))
    specs = [("seg", _v(A), _v(B)), edge_spec(rng, close, B, C, float(rng.uniform(0.1, 0.4))),
             ("seg", _v(C), _v(A))]
    if not _clear(specs, 0.0, 0.0):
        specs[1] = ("seg", _v(B), _v(C))
    specs = _fix_circle(specs)
    poly = ring_polygon(specs)
    if not poly.is_valid:
        specs[1] = ("seg", _v(B), _v(C))
        poly = ring_polygon(specs)
    curves = list(specs)
    if rng.random() < 0.4:     # an internal segment from a point on side AB at a small angle
        psi = math.radians(_log_uniform(rng, 3.0, 30.0))
        start = B * float(rng.uniform(0.5, 0.8))
        end = start + 0.3 * np.array([math.cos(psi), math.sin(psi)])
        inside = ring_polygon(specs).contains(LineString([start + 1e-3 * (end - start), end]))
        if poly.buffer(-0.02).contains(Point(end)) and inside:
            curves += [("seg", _v(A), _v(start)), ("seg", _v(start), _v(B)), ("seg", _v(start), _v(end))]
            curves.remove(specs[0])
    return Geometry(curves, [], poly, specs)


def _sliver(rng: np.random.Generator, seed: int, category: str) -> Case:
    """A thin strip (thickness 1e-3 .. 3e-2 of its length), straight or curved."""
    t = _log_uniform(rng, 1e-3, 3e-2)
    L = 2.0
    if rng.random() < 0.5:
        verts = np.array([[0, 0], [L, 0], [L, t], [0, t]], dtype=float)
        curves = [("seg", _v(verts[i]), _v(verts[(i + 1) % 4])) for i in range(4)]
        region = Polygon(verts)
        angle_along = 0.0
    else:            # thin annular sector: two concentric arcs and two segments
        r, sweep = 1.0, float(rng.uniform(0.5, 2.0))
        curves = [("arc", [0.0, 0.0], r, 0.0, sweep), ("arc", [0.0, 0.0], r + t, 0.0, sweep),
                  ("seg", [r, 0.0], [r + t, 0.0]),
                  ("seg", [r * math.cos(sweep), r * math.sin(sweep)],
                   [(r + t) * math.cos(sweep), (r + t) * math.sin(sweep)])]
        region = ring_polygon([curves[0], curves[3], curves[1], curves[2]])
        angle_along = None
    k = float(rng.uniform(2.0, 6.0))              # triangles across the thickness
    h2 = t / k
    target = _target(rng, 300, 2500)
    h1 = region.area / (UNIT_TRIANGLE * target * h2)
    ratio = h1 / h2
    geo = Geometry(curves, [], region, curves)
    if rng.random() < 0.5 and angle_along == 0.0:
        metric = {"kind": "constant", "h1": h1, "h2": h2, "angle": 0.0}
    elif angle_along == 0.0:   # a tanh front across the strip (issue 12 item 3)
        fine = h1 / float(rng.uniform(5, 20))
        metric = {"kind": "intersect", "parts": [
            {"kind": "constant", "h1": h1, "h2": h2, "angle": 0.0},
            {"kind": "front", "fine": fine, "coarse": h1, "along": h1, "width": float(rng.uniform(0.02, 0.1)),
             "line": [1.0, 0.0, float(rng.uniform(0.3, 1.7))]}]}
    else:                       # follows the arcs: a vortex about their centre
        metric = {"kind": "vortex", "h1": h1, "h2": h2, "center": [0.0, 0.0]}
    return _valid(seed, category, geo, metric, ratio, note=f"thickness {t:.3g}")


_EXPRESSIONS = (
    "{h}*(1 + {a}*sin({k}*x + {p}))",
    "{h}*(1 + {a}*cos({k}*y)*sin({k}*x))",
    "{f} + {g}*abs(y - ({c}))",
    "{f} + {g}*hypot(x - ({c}), y - ({d}))",
    "min({h}, {f} + {g}*sqrt((x - ({c}))**2 + (y - ({d}))**2))",
    "where(x < {c}, {h}, {f})",
    "{f} + ({h} - {f})*tanh(abs(x*{cs} + y*{sn} - ({c}))/{w})",
    "clip({h}*(1 + x*x + y*y)/2, {f}, {h})",
)


def _expression(rng: np.random.Generator, h: float) -> str:
    """A random valid size expression of typical size ``h`` in unit coordinates."""
    tpl = str(rng.choice(list(_EXPRESSIONS)))
    f = h / float(rng.uniform(2, 6))
    d = float(rng.uniform(0, TAU))
    return tpl.format(h=f"{h:.6g}", a=f"{rng.uniform(0.1, 0.7):.4g}", k=f"{rng.uniform(1, 8):.4g}",
                      p=f"{rng.uniform(0, 6):.4g}", f=f"{f:.6g}", g=f"{rng.uniform(0.1, 1.0) * h:.6g}",
                      c=f"{rng.uniform(-0.7, 0.7):.4g}", d=f"{rng.uniform(-0.7, 0.7):.4g}",
                      cs=f"{math.cos(d):.6g}", sn=f"{math.sin(d):.6g}", w=f"{rng.uniform(0.05, 0.3):.4g}")


def _layer_triangles(spec: Spec, h_tangent: float, ratio: float, growth: float) -> float:
    """Unit triangles in one side of a boundary layer along curve ``spec`` (normal size
    ``ratio * h_tangent`` growing by ``growth``, up to ``h_tangent``):
    ``length * ln(1/ratio) / ((growth - 1) h_tangent)`` over the unit triangle's area."""
    xy = sample(spec, 512)
    length = float(np.hypot(*np.diff(xy, axis=0).T).sum())
    return length * math.log(1.0 / ratio) / ((growth - 1.0) * h_tangent) / (math.sqrt(3.0) / 4.0)


def _budget(rng: np.random.Generator, seed: int, category: str) -> Case:
    """Budgets: metrics asking for billions of triangles, a ``max_sites`` below the expected
    count (SiteBudgetError, before any work), and huge ``max_sites`` values (valid)."""
    geo = _basic(rng, "mix")
    pick = int(rng.integers(0, 4))
    if pick == 0:
        h = _log_uniform(rng, 1e-6, 1e-4)
        metric = {"kind": "constant", "h1": h * float(rng.uniform(1, 50)), "h2": h, "angle": 0.3}
        return Case(seed, category, geo.curves, geo.points, metric, expect="SiteBudgetError",
                    note="metric asks for far more than max_sites")
    if pick == 1:
        target = _target(rng, 1000, 3000)
        metric = constant_for(rng, geo.region.area, _log_uniform(rng, 1, 10), target)
        return Case(seed, category, geo.curves, geo.points, metric,
                    options={"max_sites": int(rng.integers(1, target / 8))},
                    expect="SiteBudgetError", note="max_sites below the expected count")
    if pick == 2:
        h = _log_uniform(rng, 1e-5, 1e-4)
        bl = {"kind": "boundary_layer", "curves": [0], "h_normal": h * 1e-2, "h_tangent": h, "growth": 1.2}
        metric = {"kind": "intersect", "parts": [bl, {"kind": "constant", "h1": 0.1, "h2": 0.1, "angle": 0.0}]}
        # the layer alone asks for 0.5-8 million triangles (curve 0's length, 0.4-1.9, over
        # h): as many as the default budget of 1e6 sites allows, or less (a valid, huge request
        # beyond the campaign's 30 s); a budget from the layer's own count makes the request
        # exceed it by 5-50x on every curve
        need = _layer_triangles(geo.curves[0], h, 1e-2, 1.2)
        return Case(seed, category, geo.curves, geo.points, metric, expect="SiteBudgetError",
                    options={"max_sites": max(1, int(need / 2 / _log_uniform(rng, 5.0, 50.0)))},
                    note="boundary layer asking for far more than max_sites")
    ratio = _log_uniform(rng, 1, 10)
    metric = constant_for(rng, geo.region.area, ratio, _target(rng))
    return _valid(seed, category, geo, metric, ratio,
                  options={"max_sites": int(rng.choice([10 ** 9, 10 ** 12, 2 ** 62]))},
                  note="huge max_sites")


_BAD_OPTIONS: Tuple[Tuple[str, Dict[str, Any]], ...] = (
    ("OptionError", {"h_min": 0.0}), ("OptionError", {"h_max": 0.0}), ("OptionError", {"h_min": -0.1}),
    ("OptionError", {"h_max": float("inf")}), ("OptionError", {"h_min": float("nan")}),
    ("OptionError", {"h_min": "0.1"}), ("OptionError", {"h_min": 0.3, "h_max": 0.1}),
    ("OptionError", {"min_angle": float("nan")}), ("OptionError", {"min_angle": -5.0}),
    ("OptionError", {"min_angle": 60.0}), ("OptionError", {"min_angle": 90.0}), ("OptionError", {"min_angle": True}),
    ("OptionError", {"gradation": 0.5}), ("OptionError", {"gradation": float("nan")}),
    ("OptionError", {"gradation": "1.3"}), ("OptionError", {"max_sites": 0}), ("OptionError", {"max_sites": 2.5}),
    ("OptionError", {"max_sites": -10}), ("OptionError", {"size_bound": 0.0}),
    ("OptionError", {"size_bound": float("nan")}), ("OptionError", {"seed": 1}), ("OptionError", {"progress": 3}),
    ("Cancelled", {"progress": "cancel"}), ("Cancelled", {"progress": "cancel_later"}),
)


def _bad_options(rng: np.random.Generator, seed: int, category: str) -> Case:
    geo = _basic(rng, "mix")
    metric = constant_for(rng, geo.region.area, _log_uniform(rng, 1, 10), _target(rng, 200, 1000))
    if rng.random() < 0.15:
        opts = [{"tol": float("inf")}, {"tol": -1.0}, {"tol": 10.0}, {"max_turn": float("nan")},
                {"max_turn": 0.0}][int(rng.integers(0, 5))]
        return Case(seed, category, geo.curves, geo.points, metric, domain_options=opts, expect="OptionError",
                    note="bad Domain option")
    expect, opts = _BAD_OPTIONS[int(rng.integers(0, len(_BAD_OPTIONS)))]
    return Case(seed, category, geo.curves, geo.points, metric, options=dict(opts), expect=expect,
                note="bad generate option")


def _bad_metric(rng: np.random.Generator, seed: int, category: str) -> Case:
    geo = _basic(rng, "mix")
    h = math.sqrt(geo.region.area / (UNIT_TRIANGLE * 500))
    inside = _random_point_in(rng, geo.region)
    at = _v(inside if inside is not None else (0.0, 0.0))
    picks: List[Tuple[str, Dict[str, Any], str]] = [
        ("MetricError", {"kind": "constant", "h1": -h, "h2": h, "angle": 0.0}, "negative size"),
        ("MetricError", {"kind": "constant", "h1": 0.0, "h2": h, "angle": 0.0}, "zero size"),
        ("MetricError", {"kind": "constant", "h1": float("nan"), "h2": h, "angle": 0.0}, "NaN size"),
        ("MetricError", {"kind": "constant", "h1": h, "h2": h, "angle": float("inf")}, "infinite angle"),
        ("MetricError", {"kind": "raw", "what": "indefinite"}, "indefinite tensor"),
        ("MetricError", {"kind": "raw", "what": "shape"}, "wrong shape"),
        ("MetricError", {"kind": "raw", "what": "inf", "x": at[0]}, "inf on half the domain"),
        ("MetricError", {"kind": "not_callable"}, "not callable"),
        ("MetricError", {"kind": "nan_patch", "h": h, "at": at, "r": 0.05}, "NaN in a patch"),
        ("MetricError", {"kind": "negative", "h": h, "at": at}, "size changes sign"),
        ("MetricError", {"kind": "tiny_patch", "h": h, "tiny": 1e-12, "at": at, "r": 0.05},
         "size 1e-12 in a patch"),
        ("MetricError", {"kind": "expressions", "h1": f"abs(x - ({at[0]:.9f}))", "h2": f"{h:.6g}"},
         "vanishes on a line"),
        ("MetricError", {"kind": "expressions", "h1": f"{h:.6g}", "h2": f"{h:.6g} + 0*log(x - ({at[0]:.6g}))"},
         "log of a negative"),
        ("MetricError", {"kind": "expressions", "h1": f"{h:.6g}/(x - x)", "h2": f"{h:.6g}"}, "division by zero"),
        ("MetricError", {"kind": "boundary_layer", "curves": [0], "h_normal": -1.0, "h_tangent": h, "growth": 1.2},
         "negative h_normal"),
        ("MetricError", {"kind": "boundary_layer", "curves": [0], "h_normal": h / 10, "h_tangent": h, "growth": 0.5},
         "growth < 1"),
        ("ExpressionError", {"kind": "expressions", "h1": "0.1 +", "h2": "0.1"}, "syntax error"),
        ("ExpressionError", {"kind": "expressions", "h1": "__import__('os')", "h2": "0.1"}, "forbidden call"),
        ("ExpressionError", {"kind": "expressions", "h1": "x.real", "h2": "0.1"}, "attribute"),
        ("ExpressionError", {"kind": "expressions", "h1": "z + 1", "h2": "0.1"}, "unknown name"),
        ("ExpressionError", {"kind": "expressions", "h1": "x**1000", "h2": "0.1"}, "huge exponent"),
        ("ExpressionError", {"kind": "expressions", "h1": "'0.1'", "h2": "0.1"}, "string"),
    ]
    expect, metric, note = picks[int(rng.integers(0, len(picks)))]
    return Case(seed, category, geo.curves, geo.points, metric, expect=expect, note=note)


def _bad_geometry(rng: np.random.Generator, seed: int, category: str) -> Case:
    """Invalid geometry of known kinds, each with the error ``Domain`` documents."""
    geo = _basic(rng, "curves")
    ok_metric = constant_for(rng, 3.0, 1.0, 500)
    outer = [s for s in geo.outer]
    pick = int(rng.integers(0, 13))
    verts = star_vertices(rng, 6)
    ring = [("seg", _v(verts[i]), _v(verts[(i + 1) % 6])) for i in range(6)]
    if pick == 0:    # bow tie
        c = [("seg", [0, 0], [1, 1]), ("seg", [1, 1], [1, 0]), ("seg", [1, 0], [0, 1]), ("seg", [0, 1], [0, 0])]
        return Case(seed, category, c, [], ok_metric, expect="IntersectionError", note="bow tie")
    if pick == 1:    # a hole crossing the outer boundary
        p = sample(outer[0], 5)[2]
        return Case(seed, category, outer + [("arc", _v(p), 0.2, 0.0, TAU)], [], ok_metric,
                    expect="IntersectionError", note="hole crossing the boundary")
    if pick == 2:    # two overlapping holes
        c = _v(_random_point_in(rng, geo.region.buffer(-0.4)) if not geo.region.buffer(-0.4).is_empty else (0, 0))
        holes = [("arc", c, 0.15, 0.0, TAU), ("arc", [c[0] + 0.1, c[1]], 0.15, 0.0, TAU)]
        return Case(seed, category, outer + holes, [], ok_metric, expect="IntersectionError", note="overlapping holes")
    if pick == 3:    # open chain only
        return Case(seed, category, ring[:-1], [], ok_metric, expect="NoRegionError", note="open chain")
    if pick == 4:    # zero-length segment
        return Case(seed, category, ring + [("seg", ring[0][1], ring[0][1])], [], ok_metric,
                    expect="GeometryError", note="zero-length segment")
    if pick == 5:    # NaN coordinate
        bad = list(ring)
        bad[2] = ("seg", bad[2][1], [float("nan"), 0.0])
        return Case(seed, category, bad, [], ok_metric, expect="GeometryError", note="NaN coordinate")
    if pick == 6:    # decreasing knots
        P, Q = verts[0], verts[1]
        bad = list(ring)
        bad[0] = ("bsp", [_v(P), _v(0.5 * (P + Q)), _v(Q)], [0, 0, 0, 1, 0.5, 1], 2, None)
        return Case(seed, category, bad, [], ok_metric, expect="GeometryError", note="decreasing knots")
    if pick == 7:    # point outside every region
        return Case(seed, category, ring, [(5.0, 5.0)], ok_metric, expect="GeometryError", note="point outside")
    if pick == 8:    # point on a curve
        p = sample(ring[1], 3)[1]
        return Case(seed, category, ring, [(float(p[0]), float(p[1]))], ok_metric, expect="GeometryError",
                    note="point on a curve")
    if pick == 9:    # internal segment crossing the boundary
        return Case(seed, category, ring + [("seg", [0.0, 0.0], [3.0, 0.2])], [], ok_metric,
                    expect="IntersectionError", note="internal curve crossing the boundary")
    if pick == 10:   # overlapping collinear segments
        P, Q = np.array(ring[0][1]), np.array(ring[0][2])
        return Case(seed, category, ring + [("seg", _v(P + 0.25 * (Q - P)), _v(P + 0.75 * (Q - P)))], [], ok_metric,
                    expect="IntersectionError", note="overlapping segments")
    if pick == 11:   # coordinates beyond the supported range
        big = [transform_spec(s, 1e200, (0, 0)) for s in ring]
        return Case(seed, category, big, [], {"kind": "constant", "h1": 1e199, "h2": 1e199, "angle": 0.0},
                    expect="GeometryError", note="coordinates 1e200")
    # degenerate Bezier (all control points equal)
    bad = list(ring)
    bad[0] = ("bez", [ring[0][1]] * 4)
    return Case(seed, category, bad, [], ok_metric, expect="GeometryError", note="degenerate Bezier")


def draw(seed: int) -> Case:
    """The campaign case of ``seed`` (deterministic)."""
    seed = int(seed)
    category = CATEGORIES[seed % len(CATEGORIES)]
    rng = np.random.default_rng([seed, 12])
    if category in ("polygon", "curves", "holes_islands", "internal"):
        geo = _basic(rng, category)
        ratio = _log_uniform(rng, 1.0, 10.0)
        return _valid(seed, category, geo, constant_for(rng, geo.region.area, ratio, _target(rng)), ratio)
    if category == "small_angles":
        geo = _small_angle_geometry(rng)
        ratio = _log_uniform(rng, 1.0, 5.0)
        return _valid(seed, category, geo, constant_for(rng, geo.region.area, ratio, _target(rng)), ratio)
    if category == "sliver":
        return _sliver(rng, seed, category)
    if category == "anisotropy":
        geo = _basic(rng, "mix")
        ratio = _log_uniform(rng, 30.0, 1000.0)
        return _valid(seed, category, geo, constant_for(rng, geo.region.area, ratio, _target(rng, 200, 1500)), ratio)
    if category == "rotating":
        geo = _basic(rng, "mix")
        ratio = _log_uniform(rng, 2.0, 50.0)
        kind = "rotating" if rng.random() < 0.6 else "vortex"
        return _valid(seed, category, geo, draw_metric(rng, kind, geo, ratio, _target(rng, 200, 2000)), ratio)
    if category == "front":
        geo = _basic(rng, "mix")
        ratio = _log_uniform(rng, 3.0, 100.0)
        return _valid(seed, category, geo, draw_metric(rng, "front", geo, ratio, _target(rng, 200, 1000)), ratio)
    if category == "boundary_layer":
        geo = _basic(rng, "mix")
        h = math.sqrt(geo.region.area / (UNIT_TRIANGLE * _target(rng, 150, 800)))
        n_outer = len(geo.outer)
        chosen = sorted({int(i) for i in rng.integers(0, len(geo.curves), int(rng.integers(1, 4)))})
        if not any(i < n_outer for i in chosen):
            chosen = [0] + chosen
        ht = h * float(rng.uniform(0.3, 1.0))
        hn = ht * _log_uniform(rng, 1e-4, 0.1)
        bl = {"kind": "boundary_layer", "curves": chosen, "h_normal": hn, "h_tangent": ht,
              "growth": float(rng.uniform(1.1, 1.5))}
        metric = {"kind": "intersect", "parts": [bl, {"kind": "constant", "h1": h, "h2": h, "angle": 0.0}]}
        return _valid(seed, category, geo, metric, ht / hn)
    if category == "expression":
        geo = _basic(rng, "mix")
        h = math.sqrt(geo.region.area / (UNIT_TRIANGLE * _target(rng, 100, 600)))
        ratio = _log_uniform(rng, 1.0, 8.0)
        metric = {"kind": "expressions", "h1": _expression(rng, h), "h2": _expression(rng, h / ratio),
                  "angle": str(rng.choice(["0", "0.3", f"{rng.uniform(0.2, 1.5):.3g}*x", "atan2(y, x)"]))}
        return _valid(seed, category, geo, metric, ratio * 6.0)
    if category == "scale":
        geo = _basic(rng, "mix")
        s = 10.0 ** float(rng.uniform(-6, 6))
        off = (s * float(rng.uniform(-20, 20)), s * float(rng.uniform(-20, 20))) if rng.random() < 0.5 else (0.0, 0.0)
        ratio = _log_uniform(rng, 1.0, 20.0)
        kind = str(rng.choice(["constant", "constant", "rotating", "front"]))
        metric = draw_metric(rng, kind, geo, ratio, _target(rng, 200, 1500))
        return Case(seed, category, [transform_spec(c, s, off) for c in geo.curves],
                    [(s * x + off[0], s * y + off[1]) for x, y in geo.points], metric, ratio=ratio,
                    scale=s, offset=off, note=f"scale {s:.3g}")
    if category == "budget":
        return _budget(rng, seed, category)
    if category == "bad_metric":
        return _bad_metric(rng, seed, category)
    if category == "bad_options":
        return _bad_options(rng, seed, category)
    return _bad_geometry(rng, seed, category)


def build(case: Case):
    """``(domain, metric, options)`` of a case; raises whatever anisomesh raises."""
    import anisomesh
    curves = [make_curve(s) for s in case.curves]
    domain = anisomesh.Domain(curves, points=case.points, **case.domain_options)
    metric = build_metric(case.metric, curves, case.scale, case.offset)
    options = dict(case.options)
    if options.get("progress") == "cancel":
        options["progress"] = lambda fraction, message: False
    elif options.get("progress") == "cancel_later":
        options["progress"] = lambda fraction, message: fraction < 0.05
    return domain, metric, options
