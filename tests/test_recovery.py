"""Hessian recovery (least-squares quadratic fits): exact on quadratics, converging on smooth
functions, and specific errors for bad input.  Every source mesh is made by the engine and
verified."""
from __future__ import annotations

import math

import numpy as np
import pytest

import anisomesh
from anisomesh import metric as am
from anisomesh.errors import MetricError
from anisomesh.geometry import CircularArc, Domain, Segment
from anisomesh.metric import recover_hessian


def square_domain():
    c = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    return Domain([Segment(c[i], c[(i + 1) % 4]) for i in range(4)])


def plate_with_hole():
    c = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)]
    return Domain([Segment(c[i], c[(i + 1) % 4]) for i in range(4)]
                  + [CircularArc((1.0, 0.5), 0.25, 0.0, 2 * math.pi)])


def verified_mesh(domain, h):
    mesh = anisomesh.generate(domain, am.constant(h, h))
    report = anisomesh.verify(mesh, domain, mesh.metric)
    assert report.ok, str(report)
    return mesh


def quadratic(p):
    x, y = p[:, 0], p[:, 1]
    return 3.0 * x * x - 2.0 * x * y + 0.5 * y * y + x - 4.0 * y + 7.0


QUADRATIC_HESSIAN = np.array([[6.0, -2.0], [-2.0, 1.0]])


@pytest.mark.parametrize("order", [3, 6])
@pytest.mark.parametrize("make_domain", [square_domain, plate_with_hole])
def test_exact_on_quadratics_at_every_node(order, make_domain):
    domain = make_domain()
    mesh = verified_mesh(domain, 0.12)
    pts, tri = (mesh.points, mesh.triangles) if order == 3 else mesh.to_tria6()
    H = recover_hessian(pts, tri, quadratic(pts))
    assert H.shape == (len(pts), 2, 2)
    err = np.abs(H - QUADRATIC_HESSIAN).max(axis=(1, 2))
    boundary = np.unique(mesh.edges)
    assert len(boundary) > 20
    assert err.max() < 1e-8, (err.argmax(), err.max())
    assert err[boundary].max() < 1e-8


def test_several_fields_at_once():
    mesh = verified_mesh(square_domain(), 0.15)
    p = mesh.points
    values = np.stack([quadratic(p), p[:, 0] + 2 * p[:, 1], -quadratic(p)], axis=1)
    H = recover_hessian(p, mesh.triangles, values)
    assert H.shape == (len(p), 3, 2, 2)
    assert np.abs(H[:, 0] - QUADRATIC_HESSIAN).max() < 1e-8
    assert np.abs(H[:, 1]).max() < 1e-8
    assert np.abs(H[:, 2] + QUADRATIC_HESSIAN).max() < 1e-8


def smooth(p):
    return np.sin(3.0 * p[:, 0]) * np.cos(2.0 * p[:, 1])


def smooth_hessian(p):
    s, c = np.sin(3.0 * p[:, 0]), np.cos(2.0 * p[:, 1])
    cs, sn = np.cos(3.0 * p[:, 0]), np.sin(2.0 * p[:, 1])
    H = np.empty((len(p), 2, 2))
    H[:, 0, 0], H[:, 1, 1] = -9.0 * s * c, -4.0 * s * c
    H[:, 0, 1] = H[:, 1, 0] = -6.0 * cs * sn
    return H


@pytest.mark.parametrize("order", [3, 6])
def test_converges_on_a_smooth_function(order):
    """Halving the size twice: RMS error at least first order (measured about 1.4-1.6),
    the largest error (at boundary nodes) about first order."""
    hs, rms, worst = [0.1, 0.05, 0.025], [], []
    for h in hs:
        mesh = verified_mesh(square_domain(), h)
        pts, tri = (mesh.points, mesh.triangles) if order == 3 else mesh.to_tria6()
        err = np.abs(recover_hessian(pts, tri, smooth(pts)) - smooth_hessian(pts)).max(axis=(1, 2))
        rms.append(np.sqrt(np.mean(err ** 2)))
        worst.append(err.max())
    rate = np.log(rms[0] / rms[-1]) / np.log(hs[0] / hs[-1])
    worst_rate = np.log(worst[0] / worst[-1]) / np.log(hs[0] / hs[-1])
    assert rate > 1.2, (rms, rate)
    assert worst_rate > 0.8, (worst, worst_rate)


def test_bad_input_names_the_problem():
    mesh = verified_mesh(square_domain(), 0.25)
    p, t = mesh.points, mesh.triangles
    v = quadratic(p)
    with pytest.raises(MetricError, match="values must have shape"):
        recover_hessian(p, t, v[:-1])
    bad = v.copy()
    bad[5] = np.nan
    with pytest.raises(MetricError, match="values at node 5 is not finite"):
        recover_hessian(p, t, bad)
    with pytest.raises(MetricError, match=r"points must have shape \(N, 2\)"):
        recover_hessian(p[:, :1], t, v)
    with pytest.raises(MetricError, match=r"triangles must have shape \(T, 3\) or \(T, 6\)"):
        recover_hessian(p, t[:, :2], v)
    with pytest.raises(MetricError, match="outside"):
        recover_hessian(p, t + len(p), v)
    with pytest.raises(MetricError, match="at least 6 nodes"):
        recover_hessian(p[:4], np.array([[0, 1, 2], [0, 2, 3]]), v[:4])
