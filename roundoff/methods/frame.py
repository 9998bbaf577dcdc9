"""``frame``: the textbook local-frame method (baseline).

ex along v1, ey in the base plane, ez = ex × ey; then
x = (r1² - r2² + d²) / 2d, y = (r1² - r3² + i² + j²) / 2j - (i/j) x,
z = ±sqrt(r1² - x² - y²). What most users write first.
"""

from __future__ import annotations

import numpy as np

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.core.status import Status, new_status
from roundoff.methods._common import cross, dot, nonfinite, output, split
from roundoff.methods.registry import register


@register(
    "frame",
    "textbook local frame (ex, ey, ez) — baseline",
    faithful=False,
    degree=2,
    compiled=True,
)
def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches in the local frame of p1, p2, p3 (the textbook method).

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    MethodOutput
        upper, lower (N, 3) in the compute dtype (branch order:
        docs/math.md#formula-12-and-the-branch-order) and the (N,) flags the evaluation
        decides itself.
    """
    p1, p2, p3, r = split(stations, ranges)
    v1 = p2 - p1
    v2 = p3 - p1
    d = np.sqrt(dot(v1, v1))
    ex = v1 / d
    i = dot(ex, v2)
    t = v2 - i * ex
    j = np.sqrt(dot(t, t))
    ey = t / j
    ez = cross(ex, ey)
    r1s, r2s, r3s = r[0] * r[0], r[1] * r[1], r[2] * r[2]
    x = (r1s - r2s + d * d) / (d * 2)
    y = (r1s - r3s + i * i + j * j) / (j * 2) - (i / j) * x
    z2 = r1s - x * x - y * y

    status = new_status(d.shape)
    degenerate = ~(d > 0) | ~(j > 0)
    overflow = nonfinite(d, j, i, z2) & ~degenerate
    status[overflow] |= int(Status.OVERFLOW)
    status[degenerate] |= int(Status.DEGENERATE_STATIONS)
    status[~overflow & ~degenerate & (z2 < 0)] |= int(Status.NO_REAL_SOLUTION)
    z = np.sqrt(np.maximum(z2, 0))
    base = p1 + x * ex + y * ey
    lift = z * ez
    return output(base + lift, base - lift, status)
