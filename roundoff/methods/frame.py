"""``frame``: the textbook local-frame method (baseline).

ex along v1, ey in the base plane, ez = ex × ey; then
x = (r1² - r2² + d²) / 2d, y = (r1² - r3² + i² + j²) / 2j - (i/j) x,
z = ±sqrt(r1² - x² - y²). What most users write first.
"""

from __future__ import annotations

import numpy as np

from roundoff.methods._common import cross, dot, nonfinite, split
from roundoff.methods._registry import FloatArray, MethodOutput, register
from roundoff.status import Status, new_status


@register("frame", "textbook local frame (ex, ey, ez) — baseline", faithful=False)
def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches for stations (N, 3, 3) and ranges (N, 3), in their dtype."""
    p1, p2, p3 = split(stations)
    v1 = p2 - p1
    v2 = p3 - p1
    d = np.sqrt(dot(v1, v1))
    ex = v1 / d[:, None]
    i = dot(ex, v2)
    t = v2 - i[:, None] * ex
    j = np.sqrt(dot(t, t))
    ey = t / j[:, None]
    ez = cross(ex, ey)
    r1s = ranges[:, 0] * ranges[:, 0]
    r2s = ranges[:, 1] * ranges[:, 1]
    r3s = ranges[:, 2] * ranges[:, 2]
    x = (r1s - r2s + d * d) / (d * 2)
    y = (r1s - r3s + i * i + j * j) / (j * 2) - (i / j) * x
    z2 = r1s - x * x - y * y

    status = new_status(d.shape)
    overflow = nonfinite(d, j, i, z2) & (d > 0) & (j > 0)
    degenerate = ~(d > 0) | ~(j > 0)
    status[overflow] |= int(Status.OVERFLOW)
    status[degenerate & ~overflow] |= int(Status.DEGENERATE_STATIONS)
    status[~overflow & ~degenerate & (z2 < 0)] |= int(Status.NO_REAL_SOLUTION)
    z = np.sqrt(np.maximum(z2, 0))
    base = p1 + x[:, None] * ex + y[:, None] * ey
    lift = z[:, None] * ez
    return MethodOutput(base + lift, base - lift, status)
