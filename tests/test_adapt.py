"""``anisomesh.adapt``: the adaptive loop lowers the interpolation error per node of an
analytic front against its uniform start; every step's mesh passes ``verify``."""
from __future__ import annotations

import numpy as np
import pytest

import anisomesh
from anisomesh.errors import Cancelled, MetricError, OptionError
from anisomesh.geometry import Domain, Segment
from bench.interp import Analytic, interpolation_error


def unit_square():
    c = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    return Domain([Segment(c[i], c[(i + 1) % 4]) for i in range(4)])


def front(beta: float = 15.0) -> Analytic:
    """tanh(beta (y - 0.5 - 0.2 sin(2 pi x))) with its gradient (the Hessian is not used)."""
    def phi(p):
        return p[:, 1] - 0.5 - 0.2 * np.sin(2 * np.pi * p[:, 0])

    def grad(p):
        d = beta * (1 - np.tanh(beta * phi(p)) ** 2)
        return d[:, None] * np.stack([-0.4 * np.pi * np.cos(2 * np.pi * p[:, 0]), np.ones(len(p))], axis=1)

    return Analytic("front", "tanh front", lambda p: np.tanh(beta * phi(p)), grad, None)


def test_adaptive_loop_lowers_the_error_per_node():
    domain, fn = unit_square(), front()
    reports = []

    def l2_per_node(mesh):
        reports.append(anisomesh.verify(mesh, domain, mesh.metric))
        return interpolation_error(fn, mesh.points, mesh.triangles)["L2xN"]

    result = anisomesh.adapt(domain, fn.value, 1200, iterations=2, error=l2_per_node)
    assert [h["step"] for h in result.history] == [0, 1, 2]
    assert len(reports) == 3 and all(r.ok for r in reports), [str(r) for r in reports if not r.ok]
    errors = [h["error"] for h in result.history]
    assert errors[1] < 0.5 * errors[0] and errors[2] < 0.5 * errors[0], errors
    assert abs(result.history[-1]["triangles"] / 1200 - 1) <= 0.10, result.history
    assert result.history[0]["triangles"] < 0.35 * 1200       # the uniform start: about target / 4
    assert result.mesh.n_triangles == result.history[-1]["triangles"]
    assert isinstance(result.metric, anisomesh.metric.NodalMetric)


def test_progress_spans_the_run_and_cancels():
    domain, fn = unit_square(), front(5.0)
    seen = []

    def progress(fraction, message):
        seen.append((fraction, message))
        return not message.startswith("adapt step 1/1: recovering")

    with pytest.raises(Cancelled) as info:
        anisomesh.adapt(domain, fn.value, 300, iterations=1, progress=progress)
    assert info.value.mesh is not None and anisomesh.verify(info.value.mesh, domain, info.value.mesh.metric).ok
    fractions = [f for f, _ in seen]
    assert fractions == sorted(fractions) and fractions[-1] == pytest.approx(0.5)


def test_bad_arguments():
    domain = unit_square()
    with pytest.raises(OptionError, match="iterations"):
        anisomesh.adapt(domain, lambda p: p[:, 0], 100, iterations=-1)
    with pytest.raises(OptionError, match="target"):
        anisomesh.adapt(domain, lambda p: p[:, 0], 0)
    with pytest.raises(MetricError, match="field must map"):
        anisomesh.adapt(domain, lambda p: p[:5, 0], 100, iterations=1)
