"""A user-supplied evaluation, judged beside the built-in ones.

    roundoff sweep --family generic --method examples.my_solver:solve
    roundoff report --quick --method examples.my_solver:solve
    roundoff recommend --stations 0,0,0,4,0,0,0,4,0 --method examples.my_solver:solve

The signature every evaluation shares: stations (N, 3, 3) and ranges (N, 3),
both in the compute dtype, finite, ranges non-negative; return (upper, lower,
status): (N, 3), (N, 3) in that dtype and (N,) integer flags of
roundoff.Status (0 where there is an answer).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff import Status


def solve(stations: np.ndarray[Any, Any], ranges: np.ndarray[Any, Any]) -> tuple[Any, Any, Any]:
    """Textbook local frame, with the height from the mean of the three sphere equations."""
    p1, p2, p3 = stations[:, 0], stations[:, 1], stations[:, 2]
    ex = p2 - p1
    d = np.linalg.norm(ex, axis=1)
    ex = ex / d[:, None]
    t = p3 - p1
    i = np.einsum("ij,ij->i", ex, t)
    ey = t - i[:, None] * ex
    j = np.linalg.norm(ey, axis=1)
    ey = ey / j[:, None]
    ez = np.cross(ex, ey)
    r1, r2, r3 = ranges[:, 0], ranges[:, 1], ranges[:, 2]
    x = (r1 * r1 - r2 * r2 + d * d) / (2 * d)
    y = (r1 * r1 - r3 * r3 + i * i + j * j) / (2 * j) - i / j * x
    z2 = r1 * r1 - x * x - y * y
    z = np.sqrt(np.maximum(z2, 0))
    base = p1 + x[:, None] * ex + y[:, None] * ey
    status = np.where(z2 < 0, int(Status.NO_REAL_SOLUTION), 0).astype(np.uint8)
    status[~((d > 0) & (j > 0))] = int(Status.DEGENERATE_STATIONS)
    return base + z[:, None] * ez, base - z[:, None] * ez, status
