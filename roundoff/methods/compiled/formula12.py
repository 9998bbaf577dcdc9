"""``formula12`` compiled: the scalar form of :func:`roundoff.methods.formula12.gram_quantities`
and formula (12)'s assembly, one case per iteration."""

from __future__ import annotations

from typing import Any

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.kernels.jit import kernel, like
from roundoff.methods.compiled._fused import fuse
from roundoff.methods.compiled._shared import (
    assembled,
    block_station,
    cross,
    dot,
    drive,
    row,
    run,
    sub,
    to_rows,
)


@kernel
def block(W: Any, F: Any, U: Any, count: int) -> None:
    """The kernel over the first ``count`` cases of a block (:mod:`._shared`'s layout):
    no branch and no call, so the compiler runs several cases at once.

    Parameters
    ----------
    W : ndarray, shape (18 · BLOCK,)
        Rows 0..11 the cases (stations, ranges); written: rows 12..17 both branches.
    F : ndarray of uint8, shape (BLOCK,)
        Written: the flags the evaluation decides.
    U : ndarray of uint8, shape (BLOCK,)
        Written: 0 (no case is left to an exact evaluation).
    count : int
        Cases in the block.
    """
    for c in range(count):
        p1 = block_station(W, 0, c)
        v1 = sub(block_station(W, 1, c), p1)
        v2 = sub(block_station(W, 2, c), p1)
        n = cross(v1, v2)
        D3 = dot(n, n)
        s12 = dot(v1, v1)
        s13 = dot(v2, v2)
        g = dot(v1, v2)
        r1, r2, r3 = W[row(9, c)], W[row(10, c)], W[row(11, c)]
        s14, s24, s34 = r1 * r1, r2 * r2, r3 * r3
        half = like(r1, 0.5)
        e1 = ((s12 + s14) - s24) * half  # v1·w
        e2 = ((s13 + s14) - s34) * half  # v2·w
        B2 = s12 * e2 - e1 * g
        B1 = g * e2 - e1 * s13
        D4 = (s14 * D3 + e1 * B1) - e2 * B2
        flags, upper, lower = assembled(p1, v1, v2, n, D3, B1, B2, D4, D4, False)
        to_rows(W, c, upper, lower)
        F[c] = flags
        U[c] = 0


#: The batch loop over :func:`block`, and the block kernel in trilaterate's one-pass form.
loop = drive(block, "formula12_loop")
fused = fuse(block, "formula12_fused")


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
