"""``frame`` compiled: the scalar form of :func:`roundoff.methods.frame.evaluate`."""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.kernels.jit import kernel, like, nonneg_max
from roundoff.methods.compiled._shared import (
    DEGENERATE,
    NO_REAL,
    OVERFLOW,
    cross,
    dot,
    run,
    station,
    sub,
)


@kernel
def loop(stations: Any, ranges: Any, upper: Any, lower: Any, status: Any) -> None:
    """The kernel: every case of the batch into ``upper``, ``lower``, ``status``.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
        In one float dtype (C order, writable).
    upper, lower : ndarray, shape (N, 3)
        Written: both branches.
    status : ndarray of uint8, shape (N,)
        Written: the flags the evaluation decides.
    """
    for c in range(stations.shape[0]):
        p1 = station(stations, c, 0)
        v1 = sub(station(stations, c, 1), p1)
        v2 = sub(station(stations, c, 2), p1)
        d = np.sqrt(dot(v1, v1))
        ex = (v1[0] / d, v1[1] / d, v1[2] / d)
        i = dot(ex, v2)
        t = (v2[0] - i * ex[0], v2[1] - i * ex[1], v2[2] - i * ex[2])
        j = np.sqrt(dot(t, t))
        ey = (t[0] / j, t[1] / j, t[2] / j)
        ez = cross(ex, ey)
        r1, r2, r3 = ranges[c, 0], ranges[c, 1], ranges[c, 2]
        r1s, r2s, r3s = r1 * r1, r2 * r2, r3 * r3
        two = like(d, 2.0)
        x = (r1s - r2s + d * d) / (d * two)
        y = (r1s - r3s + i * i + j * j) / (j * two) - (i / j) * x
        z2 = r1s - x * x - y * y
        zero = like(d, 0.0)
        degenerate = not (d > zero) or not (j > zero)
        finite = np.isfinite(d) and np.isfinite(j) and np.isfinite(i) and np.isfinite(z2)
        overflow = not finite and not degenerate
        flags = 0
        if overflow:
            flags |= OVERFLOW
        if degenerate:
            flags |= DEGENERATE
        if not overflow and not degenerate and z2 < zero:
            flags |= NO_REAL
        status[c] = flags
        z = np.sqrt(nonneg_max(z2))
        for k in range(3):
            base = p1[k] + x * ex[k] + y * ey[k]
            lift = z * ez[k]
            upper[c, k] = base + lift
            lower[c, k] = base - lift


def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches in the local frame of p1, p2, p3, compiled.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    MethodOutput
        Bit for bit :func:`roundoff.methods.frame.evaluate`'s.
    """
    return run(loop, stations, ranges)
