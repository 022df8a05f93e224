"""Fingerprints of the meshes the engine makes, to show that a refactoring changed none.

Run ``python3 tools/mesh_hashes.py`` from a checkout (it imports the checkout's package,
not an installed one) before and after a change: every line must stay the same.  Each line
is a case name and the SHA-256 of its mesh's points, triangles, regions, curve edges
(vertices, curves, parameters), exemptions and ``mesh.stats`` without the timings; bytes are
hashed as stored (float64 / int64, C order), so a one-ulp change shows.

The cases are the six reference cases of :mod:`anisomesh.examples` (``shock_fine``, the
slowest, takes about 8 s; all of them about 35 s on one core) and a few domains of the test
suite that take other paths through the refiner: small-angle wedges (exemptions and shells),
a slot whose corners are small through the hole, a disk with a hole, an internal chain and an isolated point, and a bare
start (``seed=False``).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
import time
from typing import Callable, Dict, List, Optional, Tuple

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir))

import numpy as np  # noqa: E402

import anisomesh  # noqa: E402
from anisomesh import examples  # noqa: E402
from anisomesh import metric as am  # noqa: E402
from anisomesh.geometry import CircularArc, Domain, Segment  # noqa: E402


def _polygon(points) -> list:
    """Segments joining ``points`` in a closed loop."""
    return [Segment(points[i], points[(i + 1) % len(points)]) for i in range(len(points))]


def _wedge(degrees: float):
    """A circular sector of the given opening at the origin (a small input angle)."""
    a = math.radians(degrees)
    tip = (math.cos(a), math.sin(a))
    domain = Domain([Segment((0, 0), (1, 0)), CircularArc((0, 0), 1.0, 0.0, a), Segment(tip, (0, 0))])
    return domain, am.constant(0.05, 0.05)


def _slot():
    """A unit square with a thin slot: its corners are small through the hole (shells)."""
    square = _polygon([(0, 0), (1, 0), (1, 1), (0, 1)])
    hole = _polygon([(0.2, 0.49), (0.8, 0.49), (0.8, 0.51), (0.2, 0.51)])
    return Domain(square + hole), am.constant(0.107, 0.107 / 5.0, math.radians(40.0))


def _internal():
    """A disk with a hole, an internal two-segment chain and an isolated point."""
    outer = [CircularArc((0, 0), 1.0, 0.0, 2 * math.pi)]
    hole = [CircularArc((0.3, 0.0), 0.25, 0.0, 2 * math.pi)]
    chain = [Segment((-0.7, -0.2), (-0.3, 0.3)), Segment((-0.3, 0.3), (-0.2, 0.6))]
    return Domain(outer + hole + chain, points=[(0.0, -0.6)]), am.constant(0.12, 0.06, 0.4)


def _bare():
    """The anisotropic square from the bare PRCG (no seeding)."""
    return Domain(_polygon([(0, 0), (1, 0), (1, 1), (0, 1)])), am.constant(0.2, 0.02, math.radians(30))


#: name -> (domain and metric, keyword arguments of generate)
CASES: Dict[str, Tuple[Callable, dict]] = {
    **{name: (examples.CASES[name], {}) for name in
       ("shock", "boundary_layer_hole", "curves", "uniform_iso", "plate_with_hole", "shock_fine")},
    "wedge_10deg": (lambda: _wedge(10.0), {}),
    "wedge_3deg": (lambda: _wedge(3.0), {}),
    "slot_40deg": (_slot, {}),
    "internal_curve_and_point": (_internal, {}),
    "bare_square": (_bare, {"seed": False}),
}


def mesh_hash(mesh: anisomesh.Mesh) -> str:
    """SHA-256 of the mesh's arrays and of its stats without timings (keys ending in ``_s``) and
    without ``grade_compiled`` (whether numba ran the gradation: how, not what; same result)."""
    h = hashlib.sha256()
    for a in (mesh.points, mesh.triangles, mesh.regions, mesh.edges, mesh.edge_curve, mesh.edge_params,
              mesh.exempt):
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    stats = {k: v for k, v in mesh.stats.items() if not k.endswith("_s") and k != "grade_compiled"}
    h.update(json.dumps(stats, sort_keys=True, default=float).encode())
    return h.hexdigest()


def main(argv: Optional[List[str]] = None) -> None:
    """Print ``name sha256 n_triangles seconds`` for every case."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="*", help="only these cases")
    args = ap.parse_args(argv)
    cases = dict(CASES)
    print(f"# {anisomesh.__file__}", file=sys.stderr)
    for name, (make, kwargs) in cases.items():
        if args.cases and name not in args.cases:
            continue
        domain, metric = make()
        t0 = time.perf_counter()
        mesh = anisomesh.generate(domain, metric, **kwargs)
        print(f"{name:26s} {mesh_hash(mesh)} {mesh.n_triangles:7d}", flush=True)
        print(f"  {name}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
