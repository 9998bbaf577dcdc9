"""``naive`` compiled: the cofactor expansions (generated from the numpy code, see
:mod:`roundoff.methods.compiled._codegen`) and formula (12)'s assembly."""

from __future__ import annotations

from typing import Any

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.kernels.jit import kernel
from roundoff.methods.compiled._cayley_menger import cm_B1, cm_B2, cm_tetrahedron, cm_triangle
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
        p2 = block_station(W, 1, c)
        p3 = block_station(W, 2, c)
        v1 = sub(p2, p1)
        v2 = sub(p3, p1)
        v3 = sub(p3, p2)
        r1, r2, r3 = W[row(9, c)], W[row(10, c)], W[row(11, c)]
        s12, s13, s14 = dot(v1, v1), dot(v2, v2), r1 * r1
        s23, s24, s34 = dot(v3, v3), r2 * r2, r3 * r3
        D3 = cm_triangle(s12, s13, s23)
        D4 = cm_tetrahedron(s12, s13, s14, s23, s24, s34)
        B1 = cm_B1(s12, s13, s14, s23, s24, s34)
        B2 = cm_B2(s12, s13, s14, s23, s24, s34)
        n = cross(v1, v2)
        flags, upper, lower = assembled(p1, v1, v2, n, D3, B1, B2, D4, D4, False)
        to_rows(W, c, upper, lower)
        F[c] = flags
        U[c] = 0


#: The batch loop over :func:`block`, and the block kernel in trilaterate's one-pass form.
loop = drive(block, "naive_loop")
fused = fuse(block, "naive_fused")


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
