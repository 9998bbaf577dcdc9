"""``stable`` compiled: the frame algorithm (:mod:`._frame`) over plain working-precision
arithmetic."""

from __future__ import annotations

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.methods.compiled import _plain
from roundoff.methods.compiled._frame import compile_over
from roundoff.methods.compiled._fused import fuse
from roundoff.methods.compiled._shared import run

loop, block = compile_over(_plain, "stable_loop")
#: The block kernel in trilaterate's one-pass form (:mod:`._fused`).
fused = fuse(block, "stable_fused")


def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches by the frame algorithm, compiled.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    MethodOutput
        Bit for bit :func:`roundoff.methods.stable.evaluate`'s.
    """
    return run(loop, stations, ranges)
