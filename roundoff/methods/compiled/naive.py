"""``naive`` compiled: the cofactor expansions (generated from the numpy code, see
:mod:`roundoff.methods.compiled._codegen`) and formula (12)'s assembly."""

from __future__ import annotations

from typing import Any

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.kernels.jit import kernel
from roundoff.methods.compiled._cayley_menger import cm_B1, cm_B2, cm_tetrahedron, cm_triangle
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
        p3 = station(stations, i, 2)
        v1 = sub(station(stations, i, 1), p1)
        v2 = sub(p3, p1)
        v3 = sub(p3, station(stations, i, 1))
        r1, r2, r3 = ranges[i, 0], ranges[i, 1], ranges[i, 2]
        s12, s13, s14 = dot(v1, v1), dot(v2, v2), r1 * r1
        s23, s24, s34 = dot(v3, v3), r2 * r2, r3 * r3
        D3 = cm_triangle(s12, s13, s23)
        D4 = cm_tetrahedron(s12, s13, s14, s23, s24, s34)
        B1 = cm_B1(s12, s13, s14, s23, s24, s34)
        B2 = cm_B2(s12, s13, s14, s23, s24, s34)
        n = cross(v1, v2)
        status[i] = assemble(p1, v1, v2, n, D3, B1, B2, D4, D4, False, upper, lower, i)


def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches of formula (12) with the determinants by cofactor expansion, compiled.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    MethodOutput
        Bit for bit :func:`roundoff.methods.naive.evaluate`'s.
    """
    return run(loop, stations, ranges)
