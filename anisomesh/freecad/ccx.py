"""Solve a FEM analysis with FreeCAD's own CalculiX machinery (``femtools.ccxtools``).

The same calls FEM's solver task panel makes, headless: ``FemToolsCcx(analysis, solver)``,
``update_objects``, ``setup_working_dir``, ``setup_ccx``, ``check_prerequisites``,
``write_inp_file``, then CalculiX, then ``load_results``.  CalculiX itself is started by
:func:`run_ccx` rather than by ccxtools' ``ccx_run`` (which blocks in ``communicate`` until ccx
ends): it runs ccx as ccxtools does (in the input file's folder, ``-i`` and the base name,
``OMP_NUM_THREADS`` from FEM's preferences) and waits for it in short slices, calling ``poll``
between them, so that a GUI can keep its event loop alive and cancel (ccx is then killed).
:func:`solve_ccx` returns the result object
the solve created and every document object it added (results, result mesh, the ``.dat``
text), so that the caller can remove the previous solve's objects once a new one succeeded.
Works on FreeCAD 0.20 and 1.x (the solver object: :func:`anisomesh.freecad.compat.make_ccx_solver`).
"""
from __future__ import annotations

import os
import subprocess
import time
from dataclasses import dataclass
from typing import Callable, List, Optional, Tuple

from ..errors import AnisomeshError, Cancelled

#: ``poll(seconds)``: called while CalculiX runs (``seconds`` since it started); False cancels
Poll = Callable[[float], Optional[bool]]
#: seconds between two calls of ``poll`` while CalculiX runs
POLL_INTERVAL = 0.05


#: proxy types of the CalculiX solver objects handed to ccxtools: the ccxtools solver (0.20,
#: 1.x; the one the tests use), the solver framework's (``ObjectsFem.makeSolverCalculix``, 0.20
#: and 1.0; an adaptation with it ran on 1.0) and the newer ``Fem::SolverCalculiX`` of 1.1+
#: (``makeSolverCalculiX``; absent from 1.0, not tried here: it carries the same CalculiX
#: properties the input writer reads, and ccxtools reads the .frd into a Fem::FemResultObject)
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
    """The analysis' one CalculiX solver object (:data:`CALCULIX_SOLVER_TYPES`); SolveError
    when it holds none or several, naming the other solvers it holds (e.g. Elmer's, which
    adaptation cannot run) and passing ``solver=`` to choose one of several."""
    found = [o for o in analysis.Group
             if getattr(getattr(o, "Proxy", None), "Type", "") in CALCULIX_SOLVER_TYPES
             and hasattr(o, "AnalysisType")]
    if len(found) != 1:
        solvers = [o for o in analysis.Group if o.isDerivedFrom("Fem::FemSolverObject")]
        bare = [o.Label for o in solvers if getattr(o, "Proxy", None) is None]
        others = [o.Label for o in solvers if o not in found and o.Label not in bare]
        hint = ""
        if bare:
            hint = (f"; solver {bare[0]!r} lost its Python proxy when the document was opened "
                    f"(import femobjects.solver_ccxtools first: compat.load_fem_solver_proxies)")
        elif others and not found:
            hint = f"; its other solvers ({', '.join(map(repr, others))}) are not CalculiX"
        elif found:
            hint = f" ({', '.join(repr(o.Label) for o in found)}): pass solver= to choose one"
        raise SolveError(f"analysis {analysis.Label!r} must hold exactly one CalculiX solver "
                         f"({', '.join(CALCULIX_SOLVER_TYPES)}), it holds {len(found)}{hint}")
    return found[0]


def solve_ccx(analysis, solver=None, work_dir: Optional[str] = None,
              ccx_binary: Optional[str] = None, poll: Optional[Poll] = None) -> Solved:
    """Write, run and read back CalculiX for ``analysis``; keeps earlier results (the caller
    decides what to remove).  ``work_dir``: the solver's working folder (default: FEM's,
    from its preferences); ``ccx_binary``: the ccx executable (default: FEM's lookup);
    ``poll``: see :func:`run_ccx` (returning False, or raising, kills ccx; then nothing of
    this solve stays in the document).
    Raises :class:`SolveError` with FEM's or CalculiX's message when no result comes back,
    ``Cancelled`` when ``poll`` returned False."""
    solver = solver or ccx_solver_of(analysis)
    doc = analysis.Document
    before = {o.Name for o in doc.Objects}
    started = time.perf_counter()
    try:
        result, inp = _solve(analysis, solver, work_dir, ccx_binary, poll)
    except Exception:
        remove_objects(doc, [o.Name for o in doc.Objects if o.Name not in before])
        raise
    created = [o.Name for o in doc.Objects if o.Name not in before]
    return Solved(result, created, time.perf_counter() - started, inp)


def _solve(analysis, solver, work_dir, ccx_binary, poll):
    """The steps of :func:`solve_ccx`; returns (the new result object, the input file)."""
    from femtools import ccxtools

    before = {o.Name for o in analysis.Document.Objects}
    fea = ccxtools.FemToolsCcx(analysis, solver)
    fea.update_objects()
    if work_dir is not None:
        os.makedirs(work_dir, exist_ok=True)
    fea.setup_working_dir(work_dir)          # None: FEM's folder
    fea.setup_ccx(ccx_binary)                # None: FEM's lookup
    if getattr(fea, "ccx_binary_present", True) is False:
        raise SolveError(f"analysis {analysis.Label!r}: CalculiX (ccx) not found ({fea.ccx_binary!r})")
    message = fea.check_prerequisites()
    if message:
        raise SolveError(f"analysis {analysis.Label!r} cannot be solved: {message.strip()}")
    fea.write_inp_file()
    if not fea.inp_file_name:
        raise SolveError(f"analysis {analysis.Label!r}: FEM wrote no CalculiX input file")
    code, output = run_ccx(fea.ccx_binary, fea.inp_file_name, poll)
    fea.load_results()
    results = [o for o in analysis.Document.Objects
               if o.Name not in before and o.isDerivedFrom("Fem::FemResultObject")]
    if not results:
        raise SolveError(f"analysis {analysis.Label!r}: CalculiX gave no result (exit code {code}) "
                         f"{output.strip()[-400:]}".strip())
    return results[0], fea.inp_file_name


def _ccx_threads() -> int:
    """OpenMP threads for ccx as ccxtools chooses them: FEM's ``AnalysisNumCPUs`` preference
    when above 1, else every CPU."""
    import multiprocessing

    import FreeCAD
    chosen = FreeCAD.ParamGet("User parameter:BaseApp/Preferences/Mod/Fem/Ccx").GetInt("AnalysisNumCPUs", 1)
    return chosen if chosen > 1 else multiprocessing.cpu_count()


def run_ccx(binary: str, inp_file: str, poll: Optional[Poll] = None) -> Tuple[int, str]:
    """Run CalculiX ``binary`` on ``inp_file`` in its folder; returns (exit code, its output:
    standard error, or standard output when that is empty).

    The output goes to ``<base>.ccx_stdout.txt``/``.ccx_stderr.txt`` beside the input file (no
    pipe to fill up while nobody reads it).  While ccx runs, ``poll(seconds)`` is called
    before each wait of :data:`POLL_INTERVAL` s (so at least once); when it returns False
    ccx is killed and ``Cancelled`` raised, and when it raises, ccx is killed and the error
    passes on."""
    folder, name = os.path.split(os.path.abspath(inp_file))
    base = os.path.splitext(name)[0]
    env = dict(os.environ, OMP_NUM_THREADS=str(_ccx_threads()))
    out_path, err_path = (os.path.join(folder, f"{base}.ccx_{s}.txt") for s in ("stdout", "stderr"))
    started = time.perf_counter()
    with open(out_path, "wb") as out, open(err_path, "wb") as err:
        proc = subprocess.Popen([binary, "-i", base], cwd=folder, stdout=out, stderr=err, env=env)
        try:
            while True:
                if poll is not None and poll(time.perf_counter() - started) is False:
                    raise Cancelled(f"CalculiX run on {name} cancelled (ccx killed)")
                try:
                    code = proc.wait(timeout=POLL_INTERVAL if poll is not None else None)
                    break
                except subprocess.TimeoutExpired:
                    continue
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    texts = []
    for path in (err_path, out_path):
        with open(path, "rb") as fh:
            texts.append(fh.read().decode(errors="replace"))
    return code, texts[0] if texts[0].strip() else texts[1]


def remove_objects(doc, names: List[str]) -> None:
    """Remove the named objects from ``doc`` (those already gone are skipped)."""
    for name in names:
        if doc.getObject(name) is not None:
            doc.removeObject(name)
