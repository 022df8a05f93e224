"""Reference values and the nodes a series needs for an error, from peak stresses alone.

``richardson`` estimates the converged peak of a refinement sequence whose sizes halve from
one level to the next (observed order from the last three levels); ``nodes_for`` interpolates
an error-vs-nodes series (log-log, between the two measured meshes around the crossing).
Pure numpy: no FreeCAD here, so the logic is testable on numbers.
"""
from __future__ import annotations

import math
from typing import Dict, List, Optional, Sequence

#: observed orders outside this band make the extrapolation untrustworthy (noise, a
#: non-asymptotic sequence): the finest value is the reference then
ORDER_BAND = (0.5, 8.0)


def richardson(values: Sequence[float], ratio: float = 2.0) -> Dict[str, Optional[float]]:
    """Converged estimate of ``values`` (peaks on meshes whose sizes shrink by ``ratio`` per level).

    Returns ``finest``, the successive differences ``steps`` (level k+1 minus level k),
    ``order`` (observed, from the last three levels; None when they do not converge
    monotonically), ``extrapolated`` (None then too), ``reference`` (the extrapolated value
    when the order is in :data:`ORDER_BAND`, else the finest) and ``uncertainty``, the
    relative distance of the reference from the finest value, or the last relative step when
    no extrapolation was trusted.
    """
    v = [float(x) for x in values]
    if len(v) < 2:
        raise ValueError("a convergence estimate needs at least two levels")
    steps = [b - a for a, b in zip(v, v[1:])]
    order = extrapolated = None
    if len(v) >= 3 and steps[-2] != 0.0 and steps[-1] / steps[-2] > 0.0 and abs(steps[-1]) < abs(steps[-2]):
        order = math.log(steps[-2] / steps[-1]) / math.log(ratio)
        extrapolated = v[-1] + steps[-1] / (ratio ** order - 1.0)
    trusted = order is not None and ORDER_BAND[0] <= order <= ORDER_BAND[1]
    reference = extrapolated if trusted else v[-1]
    uncertainty = abs(reference - v[-1]) / abs(reference) if trusted else abs(steps[-1]) / abs(v[-1])
    return {"finest": v[-1], "steps": steps, "order": order, "extrapolated": extrapolated,
            "reference": reference, "uncertainty": uncertainty, "trusted": trusted}


def errors(peaks: Sequence[float], reference: float) -> List[float]:
    """Relative errors ``|peak - reference| / reference``."""
    return [abs(float(p) - reference) / abs(reference) for p in peaks]


def nodes_for(nodes: Sequence[int], errs: Sequence[float], target: float) -> Dict[str, object]:
    """Nodes needed for ``target`` relative error along a series (sorted by nodes here).

    The crossing is after the last mesh whose error exceeds ``target`` (so the error stays
    below it on every finer mesh measured), interpolated linearly in log(error) against
    log(nodes) with the next mesh.  Returns ``{"nodes": N, "bound": "="}``, or ``"<="`` with
    the coarsest mesh when every mesh is below target, or ``">"`` with the finest when the
    finest is still above it; ``{"nodes": None}`` for an empty series.
    """
    pairs = sorted(zip((int(n) for n in nodes), (float(e) for e in errs)))
    if not pairs:
        return {"nodes": None, "bound": None}
    above = [i for i, (_, e) in enumerate(pairs) if e > target]
    if not above:
        return {"nodes": pairs[0][0], "bound": "<="}
    j = above[-1]
    if j == len(pairs) - 1:
        return {"nodes": pairs[-1][0], "bound": ">"}
    (n0, e0), (n1, e1) = pairs[j], pairs[j + 1]
    if e1 <= 0.0:
        t = (e0 - target) / (e0 - e1)
        return {"nodes": int(round(n0 + t * (n1 - n0))), "bound": "="}
    t = (math.log(target) - math.log(e0)) / (math.log(e1) - math.log(e0))
    return {"nodes": int(round(math.exp(math.log(n0) + t * (math.log(n1) - math.log(n0))))), "bound": "="}
