"""Solution-adaptive meshing of a FEM analysis: solve, derive the metric, remesh, solve again.

:func:`adapt_analysis` drives an analysis whose mesh is an anisomesh mesh object and whose
solver is CalculiX (ccxtools): step 0 meshes the object with its current settings and solves;
every further step derives a metric from the last result (size mode "Result",
:mod:`anisomesh.freecad.result_mode`), remeshes, checks the mesh with :func:`anisomesh.verify`
and that every FEM constraint on the face still finds mesh nodes, and solves again
(:mod:`anisomesh.freecad.ccx`).  The previous step's result objects are removed once the new
solve succeeded.  A step that fails (derivation, meshing, verification, constraints, solver,
cancel) restores the last good mesh and leaves the last good result in place, says why in the
mesh object's ``Status`` and raises :class:`AdaptError` holding the history so far.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from dataclasses import field as dataclass_field
from typing import Callable, List, Optional

from ..errors import AnisomeshError, Cancelled
from ..metric.solution import PEAK_POWER
from .ccx import Solved, ccx_solver_of, remove_objects, solve_ccx
from .result_field import DEFAULT_FIELD, read_result_field
from .result_mode import ResultSizing, apply_sizing, derive_result_metric

#: ``progress(fraction, message)``: fraction of the whole adaptation in [0, 1]; False cancels
Progress = Callable[[float, str], Optional[bool]]
#: ``on_metric(step, metric)``: called with each derived metric before meshing with it
MetricHook = Callable[[int, object], None]
#: the mesh object properties a failed step restores
_RESTORED = ("FemMesh", "SizeMode", "ResultMetric", "ResultObject", "NodeCount", "TriangleCount",
             "MinMetricAngle", "MeshingTime")


@dataclass
class AdaptStep:
    """One step of an adaptation: the mesh (``nodes``, ``triangles``, ``min_metric_angle`` in
    degrees), the ``peak`` of the field on its solution (the field's units, e.g. MPa), the
    peak's relative ``change`` from the previous step (None at step 0), wall times in seconds
    (``seconds`` in all; ``mesh_seconds`` deriving + meshing + verifying, ``solve_seconds``
    CalculiX), and ``verified`` (``anisomesh.verify`` passed)."""

    step: int
    nodes: int
    triangles: int
    peak: float
    change: Optional[float]
    seconds: float
    mesh_seconds: float
    solve_seconds: float
    min_metric_angle: float
    verified: bool


@dataclass
class AdaptHistory:
    """The steps of :func:`adapt_analysis`, for the field ``field``."""

    field: str
    steps: List[AdaptStep] = dataclass_field(default_factory=list)

    def table(self) -> str:
        """The history as a fixed-width text table."""
        head = f"{'step':>4} {'nodes':>7} {'triangles':>9} {'peak ' + self.field:>22} {'change':>8} {'seconds':>8}"
        rows = [head]
        for s in self.steps:
            change = "" if s.change is None else f"{100 * s.change:+.2f}%"
            rows.append(f"{s.step:>4} {s.nodes:>7} {s.triangles:>9} {s.peak:>22.6g} {change:>8} {s.seconds:>8.2f}")
        return "\n".join(rows)

    def to_dict(self) -> dict:
        return {"field": self.field, "steps": [asdict(s) for s in self.steps]}


class AdaptError(AnisomeshError):
    """An adaptation step failed; ``history`` holds the steps that succeeded before it."""

    def __init__(self, message: str, history: AdaptHistory, cause: Optional[Exception] = None):
        super().__init__(message)
        self.history = history
        self.cause = cause


def anisomesh_mesh_of(analysis):
    """The analysis' one anisomesh mesh object (AdaptError when none or several)."""
    found = [o for o in analysis.Group
             if getattr(getattr(o, "Proxy", None), "Type", "") == "Fem::FemMeshAnisomesh"]
    if len(found) != 1:
        raise AnisomeshError(f"analysis {analysis.Label!r} must hold exactly one anisomesh mesh "
                             f"object, it holds {len(found)}")
    return found[0]


def _references(constraint):
    """(object, sub-element name) pairs of a FEM constraint's ``References``."""
    for obj, subs in getattr(constraint, "References", []) or []:
        for sub in ((subs,) if isinstance(subs, str) else subs):
            yield obj, sub


def check_constraints(analysis, mesh_obj) -> None:
    """Every FEM constraint of ``analysis`` referring to the mesh object's face finds mesh
    nodes on each referenced edge, face or vertex (AnisomeshError naming the first that does not)."""
    fm = mesh_obj.FemMesh
    for c in analysis.Group:
        for obj, sub in _references(c):
            if obj is not mesh_obj.Shape:
                continue
            element = obj.Shape.getElement(sub)
            if sub.startswith("Edge"):
                nodes = fm.getNodesByEdge(element)
            elif sub.startswith("Face"):
                nodes = fm.getNodesByFace(element)
            else:
                nodes = fm.getNodesByVertex(element)
            if not nodes:
                raise AnisomeshError(f"constraint {c.Label!r}: no mesh node on {obj.Label}.{sub}")


class _Adaptation:
    """The state of one :func:`adapt_analysis` run (its progress, the last good solve)."""

    def __init__(self, analysis, mesh_obj, solver, steps: int, work_dir, ccx_binary, verify: bool,
                 progress: Optional[Progress], on_metric: Optional[MetricHook]):
        self.analysis, self.mesh_obj, self.solver = analysis, mesh_obj, solver
        self.steps, self.work_dir, self.ccx_binary = steps, work_dir, ccx_binary
        self.verify, self.progress, self.on_metric = verify, progress, on_metric
        self.history = AdaptHistory(str(mesh_obj.ResultField))
        self.solved: Optional[Solved] = None

    def report(self, step: int, part: float, message: str, cancellable: bool = True) -> None:
        """Tell ``progress`` where we are; Cancelled when it returns False (if ``cancellable``)."""
        if self.progress is None:
            return
        answer = self.progress(min(1.0, (step + part) / (self.steps + 1)), f"step {step}: {message}")
        if answer is False and cancellable:
            raise Cancelled(f"adaptation cancelled in step {step} ({message})")

    def mesh(self, step: int):
        """Remesh the object (its current settings), verify it and its constraints; returns the
        SketchMesh."""
        from ..verify import verify
        from .feature import run
        from .sketch import build_domain

        obj = self.mesh_obj

        def engine_progress(fraction, message):
            self.report(step, 0.1 + 0.4 * float(fraction), f"meshing: {message}")
            return True

        obj.Shape.recompute()
        obj.Shape.purgeTouched()    # else ccxtools' document recompute remeshes the object
        result = run(obj, progress=engine_progress)
        obj.purgeTouched()
        if self.verify:
            self.report(step, 0.5, "verifying the mesh")
            report = verify(result.mesh, build_domain(result.sketch_geometry), result.mesh.metric,
                            min_angle=float(result.settings.min_angle))
            if not report.ok:
                raise AnisomeshError(f"the mesh of step {step} fails anisomesh.verify: "
                                     f"{'; '.join(f'{f.check}: {f.message}' for f in report.failures[:3])}")
        check_constraints(self.analysis, obj)
        return result

    def solve(self, step: int) -> Solved:
        """Solve with CalculiX; ``progress`` is told every :data:`~.ccx.POLL_INTERVAL` s while
        ccx runs, so a GUI stays responsive, and cancelling then kills ccx."""
        self.report(step, 0.6, "solving with CalculiX")

        def running(seconds: float) -> None:
            self.report(step, 0.6 + 0.35 * seconds / (seconds + 10.0), f"CalculiX running, {seconds:.1f} s")

        solved = solve_ccx(self.analysis, self.solver, self.work_dir, self.ccx_binary, poll=running)
        self.mesh_obj.ResultObject = solved.result     # the next derivation's source
        self.mesh_obj.purgeTouched()
        return solved

    def record(self, step: int, result, solved: Solved, started: float, mesh_seconds: float) -> None:
        nodal = read_result_field(solved.result, self.mesh_obj.Sketch.getGlobalPlacement(),
                                  self.history.field)
        peak = nodal.peak()
        prev = self.history.steps[-1].peak if self.history.steps else None
        change = None if prev in (None, 0.0) else (peak - prev) / abs(prev)
        self.history.steps.append(AdaptStep(
            step, int(result.femmesh.NodeCount), int(result.mesh.n_triangles), peak, change,
            time.perf_counter() - started, mesh_seconds, solved.seconds,
            float(result.min_metric_angle), bool(self.verify)))

    def run_step(self, step: int) -> None:
        started = time.perf_counter()
        if step > 0:
            self.report(step, 0.0, "deriving the metric from the result")
            metric = derive_result_metric(self.mesh_obj, self.solved.result)
            if self.on_metric is not None:
                self.on_metric(step, metric)
        result = self.mesh(step)
        mesh_seconds = time.perf_counter() - started
        solved = self.solve(step)
        try:
            self.record(step, result, solved, started, mesh_seconds)
        except Exception:
            remove_objects(self.analysis.Document, solved.created)
            raise
        if self.solved is not None:
            remove_objects(self.analysis.Document, self.solved.created)
        self.solved = solved
        last = self.history.steps[-1]
        self.report(step, 1.0, f"{last.nodes} nodes, peak {last.peak:.6g}", cancellable=False)

    def guarded_step(self, step: int) -> None:
        """:meth:`run_step`; on failure restore the last good mesh and raise AdaptError."""
        obj = self.mesh_obj
        saved = {name: getattr(obj, name) for name in _RESTORED}
        saved["FemMesh"] = saved["FemMesh"].copy()
        try:
            self.run_step(step)
        except Exception as exc:
            for name, value in saved.items():
                setattr(obj, name, value)
            why = f"adaptation step {step} failed: {exc}"
            kept = "kept the previous mesh and result" if step > 0 else "kept the previous mesh"
            obj.Status = f"Failed: {why} ({kept})"
            obj.purgeTouched()
            raise AdaptError(f"{obj.Label}: {why} ({kept})", self.history, exc) from exc


def adapt_analysis(analysis, field: str = DEFAULT_FIELD, target_nodes: int = 2000, iterations: int = 3, *,
                   norm: float = 2.0, h_min: float = 0.0, h_max: float = 0.0, max_ratio: float = 0.0,
                   peak_weight: float = PEAK_POWER,
                   mesh=None, solver=None, work_dir: Optional[str] = None,
                   ccx_binary: Optional[str] = None, verify: bool = True,
                   progress: Optional[Progress] = None,
                   on_metric: Optional[MetricHook] = None) -> AdaptHistory:
    """Adapt the anisomesh mesh of ``analysis`` to its CalculiX solution ``iterations`` times.

    ``field``: the result field the metric follows (:mod:`anisomesh.freecad.result_field`:
    ``"vonMises"``, ``"PrincipalMax"``, ``"DisplacementLengths"``, ``"DisplacementX"``, an
    expression of them, ``;`` between several); ``target_nodes``: nodes of each adapted mesh
    asked for; ``norm`` (p of the Lp norm), ``h_min``/``h_max`` (mm, 0: none) and ``max_ratio``
    (anisotropy cap, 0: default) go to :func:`anisomesh.metric.from_field`; ``peak_weight``: the
    goal, the error weighted by ``(|field| / its peak)^peak_weight``
    (:func:`anisomesh.metric.peak_weights`; 0: the whole field alike).  The default
    (:data:`anisomesh.metric.solution.PEAK_POWER`) aims at the peak of the field, the value the
    history reports: on the FEM bench it needs fewer nodes for a given peak error than
    weighing the whole field alike.  ``mesh``/``solver``:
    the analysis' anisomesh mesh object and ccxtools solver (default: its only ones);
    ``work_dir``: CalculiX's folder (default FEM's); ``ccx_binary``: the ccx executable
    (default FEM's lookup); ``verify``: check every mesh with :func:`anisomesh.verify`;
    ``progress(fraction, message)`` returning False cancels: at once while CalculiX runs
    (ccx is killed) or meshes (at the engine's next report), else after the current phase;
    ``on_metric(step, metric)`` sees each derived metric before it is meshed (the GUI draws it).

    Step 0 meshes with the object's current settings and solves; steps 1..``iterations`` derive
    the metric from the last result, remesh and solve.  Returns the :class:`AdaptHistory`;
    the mesh object is left in size mode "Result" with the last metric stored, linking the
    newest result.  Raises :class:`AdaptError` (last good mesh and result kept) when a step
    fails; ResultFieldError before step 0 when ``field`` cannot be read from the result the
    mesh object already links.
    """
    if int(iterations) < 0:
        raise ValueError(f"iterations must be >= 0, got {iterations}")
    mesh_obj = mesh or anisomesh_mesh_of(analysis)
    if mesh_obj not in analysis.Group:
        raise AnisomeshError(f"mesh object {mesh_obj.Label!r} is not in analysis {analysis.Label!r}")
    solver = solver or ccx_solver_of(analysis)
    if mesh_obj.ResultObject is not None:     # a bad field fails now, not after a solve
        read_result_field(mesh_obj.ResultObject, mesh_obj.Sketch.getGlobalPlacement(), field)
    apply_sizing(mesh_obj, ResultSizing(field, int(target_nodes), float(norm), float(h_min),
                                        float(h_max), float(max_ratio), float(peak_weight)))
    mesh_obj.purgeTouched()
    run = _Adaptation(analysis, mesh_obj, solver, int(iterations), work_dir, ccx_binary, verify,
                      progress, on_metric)
    for step in range(int(iterations) + 1):
        run.guarded_step(step)
    return run.history
