"""Optional numba acceleration of hot kernels.

numba is not a dependency: FreeCAD's own Python may lack it (Debian packages it as
``python3-numba``; pip as ``numba``).  A kernel written for it is plain Python over numbers
and arrays; :func:`compiled` returns it compiled by ``numba.njit`` when numba can be
imported, else None, and the caller then takes its numpy path.  The algebra of a kernel is
written once and shared with that numpy path (the same functions, applied to numbers in the
compiled loop and to whole arrays by numpy), so both give the same floating-point results:
numba compiles without ``fastmath`` (no reassociation, no fused multiply-add), and
``+ - * /`` and ``sqrt`` are correctly rounded in both (the tests compare them bit for bit).

``ANISOMESH_NUMBA=0`` in the environment turns the compiled kernels off (the numpy path
everywhere).  numba is imported at the first request, not with anisomesh, since importing
it costs about half a second; compiled code is cached on disk (``cache=True``: beside the
module, or numba's user cache when that is read-only), so only the first run of an install
pays the compilation (about 4 s).  A process still pays numba's start-up, about 0.46 s CPU
(import 0.32 s, loading a cached kernel 0.14 s, measured on this project's machine; 0.84 s
when every helper was a kernel of its own, hence ``inline``), so a caller
uses a compiled kernel only where it saves more than that or numba is already
:func:`loaded`.
"""
from __future__ import annotations

import os
import sys
import warnings
from typing import Callable, Dict, Optional

_numba = None
_tried = False


def available() -> bool:
    """Whether compiled kernels are used (numba importable and not turned off)."""
    global _numba, _tried
    if not _tried:
        _tried = True
        if os.environ.get("ANISOMESH_NUMBA", "1").strip() != "0":
            try:
                import numba
                _numba = numba
            except Exception:   # absent, or broken (e.g. built for another numpy): numpy path
                _numba = None
    return _numba is not None


def loaded() -> bool:
    """Whether numba is already imported in this process (its start-up cost paid), without
    importing it."""
    return "numba" in sys.modules and available()


def compiled(fn: Callable, inline: bool = False) -> Optional[Callable]:
    """``fn`` compiled by ``numba.njit`` (cached on disk), or None without numba.  Division
    follows numpy (``error_model="numpy"``: ``x / 0`` is inf or nan, as in the numpy path,
    not ``ZeroDivisionError``).  ``inline``: a helper of other compiled functions, inlined
    into them (numba's ``inline="always"``), so that a process loads one cached kernel, not
    one per helper."""
    if not available():
        return None
    if inline:
        return _numba.njit(inline="always", error_model="numpy")(fn)
    return _numba.njit(cache=True, error_model="numpy")(fn)


def compile_errors() -> tuple:
    """The exception types of a kernel numba cannot compile (a numba too old or too new for
    it); empty without numba."""
    return (_numba.core.errors.NumbaError,) if available() else ()


def compiled_checked(fn: Callable, first_call: Callable[[Callable], object], what: str) -> Optional[Callable]:
    """``fn`` compiled as by :func:`compiled`, once ``first_call(kernel)`` has run it (which
    compiles it, or loads it from the cache); None without numba, or when this numba cannot
    compile it: then a RuntimeWarning says so, naming ``what``, and the caller takes its numpy
    path."""
    kernel = compiled(fn)
    if kernel is None:
        return None
    try:
        first_call(kernel)
    except compile_errors() as exc:
        warnings.warn(f"anisomesh: numba cannot compile {what}, using numpy: {exc}", RuntimeWarning, stacklevel=3)
        return None
    return kernel


class Kernel:
    """A compiled kernel made at its first request and kept for the process: calling it
    returns the compiled function, or None without numba or when this numba cannot compile
    it (then a RuntimeWarning says so, once, and the caller takes its numpy path).

    ``namespace`` is the kernel's module's ``globals()``: numba resolves a kernel's globals
    when it compiles it, so the ``helpers`` (global name -> plain function) are compiled
    inline into it first; then ``source`` is compiled and run once by ``first_call`` (which
    compiles it or loads it from the cache, :func:`compiled_checked`), ``what`` naming it in
    the warning.  ``source`` and ``failed`` are attributes, so a test can put an uncompilable
    kernel in its place."""

    def __init__(self, namespace: dict, helpers: Dict[str, Callable], source: Callable,
                 first_call: Callable[[Callable], object], what: str):
        self.namespace, self.helpers, self.source = namespace, helpers, source
        self.first_call, self.what = first_call, what
        self.kernel: Optional[Callable] = None
        self.failed = False

    def __call__(self) -> Optional[Callable]:
        if self.kernel is None and not self.failed and available():
            for name, fn in self.helpers.items():
                self.namespace[name] = compiled(fn, inline=True)
            self.kernel = compiled_checked(self.source, self.first_call, self.what)
            self.failed = self.kernel is None
        return self.kernel
