"""``formula12`` compiled: the scalar form of :func:`roundoff.methods.formula12.gram_quantities`
and formula (12)'s assembly, one case per iteration."""

from __future__ import annotations

from typing import Any

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.kernels.jit import kernel, like
from roundoff.methods.compiled._shared import assemble, cross, dot, run, station, sub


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
    for i in range(stations.shape[0]):
        p1 = station(stations, i, 0)
        v1 = sub(station(stations, i, 1), p1)
        v2 = sub(station(stations, i, 2), p1)
        n = cross(v1, v2)
        D3 = dot(n, n)
        s12 = dot(v1, v1)
        s13 = dot(v2, v2)
        g = dot(v1, v2)
        r1, r2, r3 = ranges[i, 0], ranges[i, 1], ranges[i, 2]
        s14, s24, s34 = r1 * r1, r2 * r2, r3 * r3
        half = like(r1, 0.5)
        e1 = ((s12 + s14) - s24) * half  # v1·w
        e2 = ((s13 + s14) - s34) * half  # v2·w
        B2 = s12 * e2 - e1 * g
        B1 = g * e2 - e1 * s13
        D4 = (s14 * D3 + e1 * B1) - e2 * B2
        status[i] = assemble(p1, v1, v2, n, D3, B1, B2, D4, D4, False, upper, lower, i)


def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches of formula (12) from Gram entries, compiled.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    MethodOutput
        Bit for bit :func:`roundoff.methods.formula12.evaluate`'s.
    """
    return run(loop, stations, ranges)
