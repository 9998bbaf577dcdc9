"""``frame`` compiled: the scalar form of :func:`roundoff.methods.frame.evaluate`."""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.kernels.jit import kernel, like, nonneg_max
from roundoff.methods.compiled._fused import fuse
from roundoff.methods.compiled._shared import (
    DEGENERATE,
    NO_REAL,
    OVERFLOW,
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
        d = np.sqrt(dot(v1, v1))
        ex = (v1[0] / d, v1[1] / d, v1[2] / d)
        i = dot(ex, v2)
        t = (v2[0] - i * ex[0], v2[1] - i * ex[1], v2[2] - i * ex[2])
        j = np.sqrt(dot(t, t))
        ey = (t[0] / j, t[1] / j, t[2] / j)
        ez = cross(ex, ey)
        r1, r2, r3 = W[row(9, c)], W[row(10, c)], W[row(11, c)]
        r1s, r2s, r3s = r1 * r1, r2 * r2, r3 * r3
        two = like(d, 2.0)
        x = (r1s - r2s + d * d) / (d * two)
        y = (r1s - r3s + i * i + j * j) / (j * two) - (i / j) * x
        z2 = r1s - x * x - y * y
        zero = like(d, 0.0)
        degenerate = (not (d > zero)) | (not (j > zero))
        finite = np.isfinite(d) & np.isfinite(j) & np.isfinite(i) & np.isfinite(z2)
        overflow = (not finite) & (not degenerate)
        flags = (OVERFLOW if overflow else 0) | (DEGENERATE if degenerate else 0)
        F[c] = flags | (NO_REAL if (not overflow) & (not degenerate) & (z2 < zero) else 0)
        U[c] = 0
        z = np.sqrt(nonneg_max(z2))
        b0 = p1[0] + x * ex[0] + y * ey[0]
        b1 = p1[1] + x * ex[1] + y * ey[1]
        b2 = p1[2] + x * ex[2] + y * ey[2]
        l0, l1, l2 = z * ez[0], z * ez[1], z * ez[2]
        to_rows(W, c, (b0 + l0, b1 + l1, b2 + l2), (b0 - l0, b1 - l1, b2 - l2))


#: The batch loop over :func:`block`, and the block kernel in trilaterate's one-pass form.
loop = drive(block, "frame_loop")
fused = fuse(block, "frame_fused")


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
