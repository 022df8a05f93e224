"""Command line: ``python -m anisomesh mesh INPUT.json -o OUT.npz`` or ``... example NAME ...``.

    python -m anisomesh mesh INPUT.json -o OUT.{npz,vtk,vtu,msh} [--png PIC.png]
                            [--min-angle A] [--gradation B|none] [--max-sites N] [--quiet]
    python -m anisomesh example NAME -o OUT.npz [--png PIC.png] [--scale S] [options as above]
    python -m anisomesh list

Options given on the command line override the JSON document's ``options``; unset ones take
:func:`anisomesh.generate`'s defaults.  After meshing the mesh is verified
(:func:`anisomesh.verify`) and the report printed.  Exit codes: 0 ok; 2 bad input (the error
is printed: invalid JSON, curve, metric or expression, unsupported output, budget exceeded
before meshing); 3 the mesh failed verification, or meshing failed (refinement stalled or
cancelled; a partial mesh, when there is one, is still written, to look at).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any, Dict, List, Optional

from .errors import AnisomeshError, Cancelled, RefinementError

EXIT_OK, EXIT_INPUT, EXIT_VERIFY = 0, 2, 3
OUTPUT_SUFFIXES = (".npz", ".vtk", ".vtu", ".msh")


def _gradation(text: str) -> Optional[float]:
    if text.lower() in ("none", "off", "no"):
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number >= 1 or 'none', got {text!r}") from None
    if not value >= 1.0:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value


def _min_angle(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of degrees, got {text!r}") from None
    if not 0.0 < value < 60.0:
        raise argparse.ArgumentTypeError(f"must be between 0 and 60 degrees, got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for tests and docs)."""
    from .examples import CASES

    parser = argparse.ArgumentParser(prog="python -m anisomesh",
                                     description="Guaranteed-quality anisotropic triangle meshes.")
    sub = parser.add_subparsers(dest="command", required=True)

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("-o", "--output", required=True,
                       help="mesh file: .npz (no extra dependency), .vtk/.vtu/.msh (needs meshio)")
        p.add_argument("--png", help="also draw the mesh into this picture (needs matplotlib)")
        # unset options stay absent from the namespace, so that "--gradation none" (None)
        # differs from no --gradation at all
        p.add_argument("--min-angle", type=_min_angle, default=argparse.SUPPRESS,
                       help="smallest angle in degrees (default 20)")
        p.add_argument("--gradation", type=_gradation, default=argparse.SUPPRESS,
                       help="size growth bound per metric unit, or 'none' (default 1.5)")
        p.add_argument("--max-sites", type=_positive_int, default=argparse.SUPPRESS, help="site budget")
        p.add_argument("-q", "--quiet", action="store_true", help="no progress output")

    p_mesh = sub.add_parser("mesh", help="mesh a JSON case (see docs/json-format.md)")
    p_mesh.add_argument("input", help="JSON case file")
    common(p_mesh)
    p_ex = sub.add_parser("example", help="mesh a built-in reference case")
    p_ex.add_argument("name", choices=sorted(CASES), metavar="NAME",
                      help="one of: " + ", ".join(sorted(CASES)))
    p_ex.add_argument("--scale", type=float, default=1.0, help="divide all sizes by this (default 1)")
    common(p_ex)
    sub.add_parser("list", help="list the built-in reference cases")
    return parser


def _check_outputs(args: argparse.Namespace) -> None:
    """Fail before meshing when an output cannot be written."""
    suffix = os.path.splitext(args.output)[1].lower()
    if suffix not in OUTPUT_SUFFIXES:
        raise ValueError(f"unsupported output {args.output!r}: use one of {', '.join(OUTPUT_SUFFIXES)}")
    if suffix != ".npz":
        try:
            import meshio  # noqa: F401
        except ImportError:
            raise ValueError(f"writing {suffix} needs meshio (pip install meshio); .npz needs nothing") from None
    if args.png:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise ValueError("--png needs matplotlib (pip install matplotlib)") from None


class Progress:
    """Progress callback printing ``[ 42%] message`` to stderr, at most every 0.5 s."""

    def __init__(self, quiet: bool, stream=None):
        self.quiet = quiet
        self.stream = stream if stream is not None else sys.stderr
        self.last = 0.0

    def __call__(self, fraction: float, message: str) -> bool:
        now = time.monotonic()
        if not self.quiet and (now - self.last >= 0.5 or fraction >= 1.0):
            self.last = now
            print(f"[{100.0 * float(fraction):5.1f}%] {message}", file=self.stream, flush=True)
        return True


def _options(args: argparse.Namespace, from_file: Dict[str, Any]) -> Dict[str, Any]:
    """Meshing options: the command line's over the document's."""
    opts = dict(from_file)
    for key in ("min_angle", "gradation", "max_sites"):
        if hasattr(args, key):
            opts[key] = getattr(args, key)
    return opts


def _write(mesh, args: argparse.Namespace, title: str) -> None:
    mesh.save(args.output)
    print(f"wrote {args.output}")
    if args.png:
        from .plot import plot_mesh
        plot_mesh(mesh, args.png, title=title)
        print(f"wrote {args.png}")


def run(args: argparse.Namespace) -> int:
    """Execute a parsed command; returns the exit code."""
    # direct imports: once the submodule anisomesh.verify is imported, the package attribute
    # ``anisomesh.verify`` is that module, not the function
    from .engine import generate
    from .examples import CASES
    from .verify import verify

    if args.command == "list":
        for name in sorted(CASES):
            doc = (CASES[name].__doc__ or "").strip().splitlines()
            print(f"{name:22s} {doc[0] if doc else ''}")
        return EXIT_OK
    try:
        _check_outputs(args)
        if args.command == "mesh":
            from .jsonio import load_case
            domain, metric, file_opts = load_case(args.input)
            title = os.path.basename(args.input)
        else:
            domain, metric = CASES[args.name](scale=args.scale)
            file_opts, title = {}, args.name
    except (AnisomeshError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    opts = _options(args, file_opts)
    start = time.perf_counter()
    try:
        mesh = generate(domain, metric, progress=Progress(args.quiet), **opts)
    except AnisomeshError as exc:
        print(f"error: {exc}", file=sys.stderr)
        partial = getattr(exc, "mesh", None)
        if partial is not None:
            _write(partial, args, f"{title} (partial)")
        return failure_code(exc)
    elapsed = time.perf_counter() - start
    print(f"{title}: {mesh.n_points} points, {mesh.n_triangles} triangles in {elapsed:.2f} s")
    kwargs = {"min_angle": opts["min_angle"]} if "min_angle" in opts else {}
    # the mesh is made for the metric after gradation: that is the one it must satisfy
    report = verify(mesh, domain, mesh.metric if mesh.metric is not None else metric, **kwargs)
    print(str(report))
    _write(mesh, args, f"{title}: {mesh.n_triangles} triangles")
    return EXIT_OK if report.ok else EXIT_VERIFY


def failure_code(exc: AnisomeshError) -> int:
    """Exit code of an error :func:`anisomesh.generate` raised: ``EXIT_VERIFY`` (3) when
    meshing itself failed (refinement stalled, was cancelled, or stopped with a partial mesh),
    ``EXIT_INPUT`` (2) when the input was refused before meshing started."""
    failed = getattr(exc, "mesh", None) is not None or isinstance(exc, (RefinementError, Cancelled))
    return EXIT_VERIFY if failed else EXIT_INPUT


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point of ``python -m anisomesh`` and the ``anisomesh`` script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
