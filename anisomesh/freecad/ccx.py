"""Solve a FEM analysis with FreeCAD's own CalculiX machinery (``femtools.ccxtools``).

The same calls FEM's solver task panel makes, headless: ``FemToolsCcx(analysis, solver)``,
``update_objects``, ``setup_working_dir``, ``setup_ccx``, ``check_prerequisites``,
``write_inp_file``, ``ccx_run``, ``load_results``.  :func:`solve_ccx` returns the result object
the solve created and every document object it added (results, result mesh, the ``.dat``
text), so that the caller can remove the previous solve's objects once a new one succeeded.
Works on FreeCAD 0.20 and 1.x (the solver object: :func:`anisomesh.freecad.compat.make_ccx_solver`).
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import List, Optional

from ..errors import AnisomeshError


#: proxy types of the CalculiX solver objects handed to ccxtools: the ccxtools solver (0.20,
#: 1.x; the one tested), the 0.20 solver framework's and 1.x's newer one (not tried here; they
#: carry the same CalculiX properties, and ccxtools reads the .frd into a Fem::FemResultObject)
CALCULIX_SOLVER_TYPES = ("Fem::SolverCcxTools", "Fem::SolverCalculix", "Fem::SolverCalculiX")


class SolveError(AnisomeshError):
    """CalculiX could not solve the analysis (names the analysis and why)."""


@dataclass
class Solved:
    """One solve: ``result`` (a ``Fem::FemResultObject``), ``created`` the names of the
    document objects it added, ``seconds`` its wall time, ``inp`` the input file written."""

    result: object
    created: List[str]
    seconds: float
    inp: str


def ccx_solver_of(analysis):
    """The analysis' one CalculiX ccxtools solver object (SolveError when none or several)."""
    found = [o for o in analysis.Group
             if getattr(getattr(o, "Proxy", None), "Type", "") in CALCULIX_SOLVER_TYPES
             and hasattr(o, "AnalysisType")]
    if len(found) != 1:
        bare = [o.Label for o in analysis.Group
                if o.isDerivedFrom("Fem::FemSolverObjectPython") and getattr(o, "Proxy", None) is None]
        hint = (f"; solver {bare[0]!r} lost its Python proxy when the document was opened "
                f"(import femobjects.solver_ccxtools first: compat.load_fem_solver_proxies)") if bare else ""
        raise SolveError(f"analysis {analysis.Label!r} must hold exactly one CalculiX solver "
                         f"(ccxtools), it holds {len(found)}{hint}")
    return found[0]


def solve_ccx(analysis, solver=None, work_dir: Optional[str] = None,
              ccx_binary: Optional[str] = None) -> Solved:
    """Write, run and read back CalculiX for ``analysis``; keeps earlier results (the caller
    decides what to remove).  ``work_dir``: the solver's working folder (default: FEM's,
    from its preferences); ``ccx_binary``: the ccx executable (default: FEM's lookup).
    Raises :class:`SolveError` with FEM's or CalculiX's message when no result comes back."""
    solver = solver or ccx_solver_of(analysis)
    doc = analysis.Document
    before = {o.Name for o in doc.Objects}
    started = time.perf_counter()
    try:
        result, inp = _solve(analysis, solver, work_dir, ccx_binary)
    except Exception:
        remove_objects(doc, [o.Name for o in doc.Objects if o.Name not in before])
        raise
    created = [o.Name for o in doc.Objects if o.Name not in before]
    return Solved(result, created, time.perf_counter() - started, inp)


def _solve(analysis, solver, work_dir, ccx_binary):
    """The steps of :func:`solve_ccx`; returns (the new result object, the input file)."""
    from femtools import ccxtools

    before = {o.Name for o in analysis.Document.Objects}
    fea = ccxtools.FemToolsCcx(analysis, solver)
    fea.update_objects()
    if work_dir is not None:
        os.makedirs(work_dir, exist_ok=True)
    fea.setup_working_dir(work_dir)          # None: FEM's folder
    fea.setup_ccx(ccx_binary)                # None: FEM's lookup
    message = fea.check_prerequisites()
    if message:
        raise SolveError(f"analysis {analysis.Label!r} cannot be solved: {message.strip()}")
    fea.write_inp_file()
    if not fea.inp_file_name:
        raise SolveError(f"analysis {analysis.Label!r}: FEM wrote no CalculiX input file")
    code = fea.ccx_run()
    if code is None and not getattr(fea, "ccx_binary_present", True):
        raise SolveError(f"analysis {analysis.Label!r}: CalculiX (ccx) not found ({fea.ccx_binary!r})")
    fea.load_results()
    results = [o for o in analysis.Document.Objects
               if o.Name not in before and o.isDerivedFrom("Fem::FemResultObject")]
    if not results:
        tail = (getattr(fea, "ccx_stderr", "") or getattr(fea, "ccx_stdout", "") or "")
        tail = tail.decode(errors="replace") if isinstance(tail, bytes) else str(tail)
        raise SolveError(f"analysis {analysis.Label!r}: CalculiX gave no result (exit code {code}) "
                         f"{tail.strip()[-400:]}".strip())
    return results[0], fea.inp_file_name


def remove_objects(doc, names: List[str]) -> None:
    """Remove the named objects from ``doc`` (those already gone are skipped)."""
    for name in names:
        if doc.getObject(name) is not None:
            doc.removeObject(name)
