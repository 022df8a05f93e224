"""``curves.encroached``: no site other than its ends is nearest on a curve edge
(docs/design.md sections 1.7 and 4.2)."""
from __future__ import annotations

import numpy as np

from .report import Report, ids_tuple
from .sites import SiteIndex
from .tensors import d2
from .topology import Topology

#: interior samples per curve edge for the encroachment test
CURVE_SAMPLES = 8


def check_encroachment(topo: Topology, index: SiteIndex, domain, report: Report) -> None:
    """Samples inside each curve edge: nearest site must be one of the edge's endpoints."""
    E, EC, EP, P, M = topo.E, topo.EC, topo.EP, topo.P, topo.M
    if not len(E):
        return
    s = np.arange(1, CURVE_SAMPLES + 1) / (CURVE_SAMPLES + 1)
    Z = np.zeros((len(E), CURVE_SAMPLES, 2))
    for c in np.unique(EC):
        k = np.flatnonzero(EC == c)
        t = EP[k, :1] + (EP[k, 1:] - EP[k, :1]) * s
        Z[k] = np.asarray(domain.curves[int(c)].point(t.ravel()), dtype=float).reshape(len(k), -1, 2)
    owner = np.repeat(E, CURVE_SAMPLES, axis=0)
    z = Z.reshape(-1, 2)
    r2 = np.minimum(d2(z, P[owner[:, 0]], M[owner[:, 0]]), d2(z, P[owner[:, 1]], M[owner[:, 1]]))
    w = index.closer_than(z, r2, owner).reshape(len(E), CURVE_SAMPLES)
    hit = np.any(w >= 0, axis=1)
    j = np.argmax(w >= 0, axis=1)
    report.add_many("curves.encroached", hit,
                    lambda i: f"curve edge {ids_tuple(E[i])} (curve {EC[i]}) is encroached by node {w[i, j[i]]}",
                    lambda i: Z[i, j[i]], lambda i: (E[i, 0], E[i, 1], w[i, j[i]]))
