"""The exact solution's rounded branches and status alone: ``certified``'s exact evaluation.

The same integers as :func:`roundoff.truth.solver.solve` (docs/truth.md#what-is-exact),
the same truncated square root and the same rounding, without the named intermediates
and the double-double remainders that only measuring errors needs.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core.dtypes import float_dtype
from roundoff.core.inputs import prepare
from roundoff.core.status import NO_ANSWER, Status
from roundoff.truth import exact
from roundoff.truth.float32 import on_float32_midpoint, round_pair_to_float32
from roundoff.truth.solver import (
    DEFAULT_PREC,
    _exact_statuses,
    _isqrt_shifted,
    _to_float,
    rational_pairs,
)


def solve_rounded(
    stations: Any, ranges: Any, *, dtype: Any = "float64", prec: int = DEFAULT_PREC
) -> tuple[npt.NDArray[np.floating[Any]], npt.NDArray[np.floating[Any]], npt.NDArray[np.uint8]]:
    """Only the rounded branches and the status of :func:`solve`, bit for bit, without
    the named intermediates (about twice as fast): ``certified``'s exact evaluation.

    Parameters
    ----------
    stations : array-like, shape (N, 3, 3)
    ranges : array-like, shape (N, 3)
    dtype : float32 or float64
        The data dtype the inputs are rounded to first, and the answers to.
    prec : int
        Bits of the reference values.

    Returns
    -------
    upper, lower : ndarray, shape (N, 3)
        ``solve(...).rounded()``.
    status : ndarray of uint8, shape (N,)
        ``solve(...).status``.
    """
    if prec < 2 * 53 + 30:
        raise ValueError(f"prec must be at least {2 * 53 + 30} bits, got {prec}")
    dt = float_dtype(dtype, argument="dtype")
    batch = prepare(stations, ranges, dt)
    if len(batch.batch_shape) != 1:
        raise ValueError(f"solve_rounded needs a batch of shape (N,), not {batch.batch_shape}")
    q, _, k = exact.exact_quantities(batch.stations, batch.ranges)
    status, _, _, has_answer = _exact_statuses(q, batch.status)
    root = _isqrt_shifted(q.F, prec)
    upper, lower, den = exact.solve_rational(q, root, prec)
    den = np.where(has_answer, den, 0)
    kk = k.astype(object)
    branches = []
    ok = den != 0
    for num in (np.stack(upper, axis=1), np.stack(lower, axis=1)):
        # The float64 rounding first; its remainder only where it decides the float32
        # rounding: hi exactly on a float32 midpoint.
        hi = np.full(num.shape, np.nan)
        if ok.any():
            hi[ok] = _to_float(num[ok], den[ok, None], kk[ok, None]).astype(np.float64)
        if dt == np.float64:
            branches.append(hi)
            continue
        lo = np.zeros_like(hi)
        tie = on_float32_midpoint(hi)
        if tie.any():
            rows = np.flatnonzero(tie.any(axis=1))
            _, lo_rows = rational_pairs(num[rows], den[rows], kk[rows])
            lo[rows] = lo_rows
        branches.append(round_pair_to_float32(hi, lo))
    with np.errstate(over="ignore", invalid="ignore"):
        big = ~np.isfinite(branches[0].astype(dt)).all(axis=1)
        big |= ~np.isfinite(branches[1].astype(dt)).all(axis=1)
    status[has_answer & big] |= int(Status.OVERFLOW)
    blank = (status & int(NO_ANSWER)) != 0
    up, low = (np.where(blank[:, None], np.nan, b).astype(dt) for b in branches)
    return up, low, status
