"""Meshing a sketch in a worker thread, so that the GUI thread keeps processing events.

:class:`BackgroundMesh` runs :func:`anisomesh.freecad.api.compute_mesh` (the Domain, the
metric and the engine: numpy and the sketch's own copies of its Part curves, no document) in a
daemon thread.  The thread that owns the document (the GUI thread) reads the progress from
``fraction``/``message``, asks to stop with :meth:`BackgroundMesh.cancel` (the engine's
progress callback then returns False and it raises ``Cancelled``), and, once ``running`` is
False, takes :meth:`BackgroundMesh.outcome` to :func:`anisomesh.freecad.api.finish_mesh`, which
builds the FEM mesh.  No Qt here: any event loop can poll it.
"""
from __future__ import annotations

import threading
from typing import Callable, Optional

from .api import ComputedMesh, compute_mesh
from .settings import MeshSettings
from .sketch import SketchGeometry


class BackgroundMesh:
    """One meshing run of ``sketch_geometry`` with ``settings`` in a worker thread; ``metric``
    (optional) replaces the settings' metric, as in :func:`~anisomesh.freecad.api.compute_mesh`."""

    def __init__(self, sketch_geometry: SketchGeometry, settings: MeshSettings,
                 metric: Optional[Callable] = None):
        self.sketch_geometry = sketch_geometry
        self.settings = settings
        self.metric = metric
        self.fraction = 0.0
        self.message = "starting"
        self._stop = threading.Event()
        self._computed: Optional[ComputedMesh] = None
        self._error: Optional[Exception] = None
        self._thread = threading.Thread(target=self._run, name="anisomesh-mesh", daemon=True)

    def start(self) -> None:
        self._thread.start()

    @property
    def running(self) -> bool:
        """True from :meth:`start` until the worker has finished, failed or been cancelled."""
        return self._thread.is_alive()

    def cancel(self) -> None:
        """Ask the worker to stop at the engine's next progress report."""
        self._stop.set()

    def wait(self, timeout: Optional[float] = None) -> bool:
        """Block until the worker has ended (or ``timeout`` s passed); True when it has."""
        self._thread.join(timeout)
        return not self.running

    def outcome(self) -> ComputedMesh:
        """The computed mesh, or the error the worker raised (``Cancelled`` after cancel)."""
        if self.running:
            raise RuntimeError("the meshing thread is still running")
        if self._error is not None:
            raise self._error
        return self._computed

    def _progress(self, fraction: float, message: str) -> bool:
        self.fraction, self.message = float(fraction), str(message)
        return not self._stop.is_set()

    def _run(self) -> None:
        try:
            self._computed = compute_mesh(self.sketch_geometry, self.settings, self._progress,
                                          self.metric)
        except Exception as exc:   # handed to the GUI thread by outcome()
            self._error = exc
