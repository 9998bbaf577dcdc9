"""What the compiled evaluations share: vectors as 3-tuples, formula (12)'s assembly with
its statuses (the scalar form of :func:`roundoff.methods._common.assemble_formula12`) and
the loop that runs a per-case kernel over a batch."""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.core.status import Status
from roundoff.kernels.jit import kernel, like, nonneg_max, writable

OVERFLOW = int(Status.OVERFLOW)
DEGENERATE = int(Status.DEGENERATE_STATIONS)
NO_REAL = int(Status.NO_REAL_SOLUTION)


@kernel
def sub(a: Any, b: Any) -> Any:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@kernel
def dot(a: Any, b: Any) -> Any:
    # Summed left to right, as roundoff.methods._common.dot.
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel
def cross(a: Any, b: Any) -> Any:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel
def finite3(a: Any) -> bool:
    return np.isfinite(a[0]) and np.isfinite(a[1]) and np.isfinite(a[2])


@kernel
def station(stations: Any, i: int, k: int) -> Any:
    return (stations[i, k, 0], stations[i, k, 1], stations[i, k, 2])


@kernel
def assemble(
    p1: Any,
    v1: Any,
    v2: Any,
    n: Any,
    D3: Any,
    B1: Any,
    B2: Any,
    D4: Any,
    sqrt_D4: Any,
    has_root: bool,
    upper: Any,
    lower: Any,
    i: int,
) -> int:
    """Formula (12) for case i into upper[i], lower[i]; returns its flags."""
    degenerate = np.isfinite(D3) and not (D3 > like(D3, 0.0))
    overflow = not (
        np.isfinite(D3)
        and np.isfinite(B1)
        and np.isfinite(B2)
        and np.isfinite(D4)
        and finite3(v1)
        and finite3(v2)
        and finite3(n)
    )
    if has_root:
        overflow = overflow or (not np.isfinite(sqrt_D4) and D4 >= like(D4, 0.0))
    overflow = overflow and not degenerate
    status = 0
    if overflow:
        status |= OVERFLOW
    if degenerate:
        status |= DEGENERATE
    if not overflow and not degenerate and D4 < like(D4, 0.0):
        status |= NO_REAL
    if has_root:
        root = sqrt_D4 if D4 > like(D4, 0.0) else like(D4, 0.0)
    else:
        root = np.sqrt(nonneg_max(D4))
    mB1 = -B1
    for k in range(3):
        foot = mB1 * v1[k] + B2 * v2[k]
        lift = root * n[k]
        upper[i, k] = p1[k] + (foot + lift) / D3
        lower[i, k] = p1[k] + (foot - lift) / D3
    return status


def run(loop: Any, stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Run a compiled loop ``loop(stations, ranges, upper, lower, status)`` over a batch.

    Parameters
    ----------
    loop : numba dispatcher
        The evaluation's kernel.
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
        In the compute dtype.

    Returns
    -------
    MethodOutput
    """
    st = writable(stations)
    rg = writable(ranges)
    n = st.shape[0]
    upper = np.empty((n, 3), dtype=st.dtype)
    lower = np.empty((n, 3), dtype=st.dtype)
    status = np.zeros(n, dtype=np.uint8)
    with np.errstate(all="ignore"):
        loop(st, rg, upper, lower, status)
    return MethodOutput(upper, lower, status)
