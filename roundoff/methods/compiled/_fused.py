"""``trilaterate`` in one pass over a block kernel: input screening, the evaluation and
the finishing of statuses, block by block while the block is in the first-level cache.

The rules are :func:`roundoff.api.solve.trilaterate`'s general path (input flags,
exactly degenerate stations, underflow, finishing); this pass applies them only where
they are decided by the case's own floats at no cost:

- every input finite, no range negative (else INVALID_INPUT or OVERFLOW decide);
- the collinearity filter certain that the stations are not collinear
  (:func:`roundoff.kernels.signs_compiled.component_certain`, the same filter);
- the largest range at least the method's decisive length (no underflow risk);
- the block kernel decided every sign (kahan's filter).

A case that fails any of these is marked ``slow``, and the caller evaluates it by the
general path: every case's answer is bit for bit the general path's (tests/test_compiled.py).
The finishing rule is :func:`roundoff.core.solution.finish`'s: a non-finite branch the
method did not explain is an OVERFLOW, and a case without an answer gets NaN branches.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.core.status import NO_ANSWER, Status
from roundoff.kernels.jit import inline_kernel, like
from roundoff.kernels.signs_compiled import component_certain
from roundoff.methods.compiled._shared import BLOCK, finite3, from_block, rebind, row, to_block

_NO_ANSWER = int(NO_ANSWER)
_OVERFLOW = int(Status.OVERFLOW)


@inline_kernel
def needs_general_path(W: Any, c: int, decisive: Any) -> bool:
    """Whether case c of a block is left to the general path (the module's list)."""
    # Written out, as every loop of a block kernel's body: no inner loop is left for the
    # compiler to vectorize instead of the loop over cases.
    x = (W[row(0, c)], W[row(3, c)], W[row(6, c)])
    y = (W[row(1, c)], W[row(4, c)], W[row(7, c)])
    z = (W[row(2, c)], W[row(5, c)], W[row(8, c)])
    r0, r1, r2 = W[row(9, c)], W[row(10, c)], W[row(11, c)]
    finite = finite3(x) & finite3(y) & finite3(z) & finite3((r0, r1, r2))
    zero = like(r0, 0.0)
    nonnegative = (r0 >= zero) & (r1 >= zero) & (r2 >= zero)
    certain = (
        component_certain(x[0], x[1], x[2], y[0], y[1], y[2])
        | component_certain(y[0], y[1], y[2], z[0], z[1], z[2])
        | component_certain(z[0], z[1], z[2], x[0], x[1], x[2])
    )
    decided = max(max(r0, r1), r2) >= decisive
    return not (finite & nonnegative & certain & decided)


@inline_kernel
def finished_flags(W: Any, c: int, flags: int) -> int:
    """Case c's flags as :func:`roundoff.core.solution.finish` leaves them: a non-finite
    branch the method did not explain is an OVERFLOW."""
    upper = (W[row(12, c)], W[row(13, c)], W[row(14, c)])
    lower = (W[row(15, c)], W[row(16, c)], W[row(17, c)])
    finite = finite3(upper) & finite3(lower)
    return flags | _OVERFLOW if (not finite) & ((flags & _NO_ANSWER) == 0) else flags


#: The block kernel :func:`fused_driver` calls, bound by :func:`fuse`.
block: Any = None


def fused_driver(
    stations: Any, ranges: Any, decisive: Any, upper: Any, lower: Any, status: Any, slow: Any
) -> None:
    """Screen, evaluate and finish a batch, BLOCK cases at a time.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
        In one float dtype, the data's and the computation's.
    decisive : float
        A largest range at least this long rules underflow out (0 where the method has
        no underflow risk).
    upper, lower : ndarray, shape (N, 3)
        Written: both branches.
    status : ndarray of uint8, shape (N,)
        Written: the flags.
    slow : ndarray of bool, shape (N,)
        Written: the cases the general path must evaluate instead.
    """
    n = stations.shape[0]
    W = np.empty(18 * BLOCK, dtype=stations.dtype)
    F = np.empty(BLOCK, dtype=np.uint8)
    U = np.empty(BLOCK, dtype=np.uint8)
    for start in range(0, n, BLOCK):
        count = min(BLOCK, n - start)
        to_block(stations, ranges, start, count, W)
        block(W, F, U, count)
        nan = like(W[0], np.nan)
        for c in range(count):
            U[c] = U[c] | (1 if needs_general_path(W, c, decisive) else 0)
            flags = finished_flags(W, c, int(F[c]))
            F[c] = flags
            # A case without an answer gets NaN branches (selects: the loop stays vector).
            blank = (flags & _NO_ANSWER) != 0
            for k in range(12, 18):
                W[row(k, c)] = nan if blank else W[row(k, c)]
        from_block(W, F, start, count, upper, lower, status)
        for c in range(count):
            slow[start + c] = U[c] != 0


def fuse(block_kernel: Any, name: str) -> Any:
    """:func:`fused_driver` compiled over a block kernel.

    Parameters
    ----------
    block_kernel : numba dispatcher
        ``block(W, F, U, count)`` (:mod:`._shared`'s block layout).
    name : str
        The compiled driver's name (its on-disk cache is kept under it).

    Returns
    -------
    numba dispatcher
        ``driver(stations, ranges, decisive, upper, lower, status, slow)``.
    """
    return rebind(fused_driver, name, block=block_kernel)
