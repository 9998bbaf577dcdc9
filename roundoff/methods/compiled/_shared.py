"""What the compiled evaluations share: vectors as 3-tuples, formula (12)'s assembly with
its statuses (the scalar form of :func:`roundoff.methods._common.assemble_formula12`), the
block layout of the block kernels with their driver, and the loops' Python entry points."""

from __future__ import annotations

import types
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.core.status import Status
from roundoff.kernels.jit import inline_kernel, kernel, like, nonneg_max, writable

OVERFLOW = int(Status.OVERFLOW)
DEGENERATE = int(Status.DEGENERATE_STATIONS)
NO_REAL = int(Status.NO_REAL_SOLUTION)


@inline_kernel
def sub(a: Any, b: Any) -> Any:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@inline_kernel
def dot(a: Any, b: Any) -> Any:
    # Summed left to right, as roundoff.methods._common.dot.
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@inline_kernel
def cross(a: Any, b: Any) -> Any:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@inline_kernel
def finite3(a: Any) -> bool:
    return np.isfinite(a[0]) & np.isfinite(a[1]) & np.isfinite(a[2])


@kernel
def station(stations: Any, i: int, k: int) -> Any:
    return (stations[i, k, 0], stations[i, k, 1], stations[i, k, 2])


@inline_kernel
def assembled(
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
) -> Any:
    """Formula (12) for one case: (flags, upper 3-tuple, lower 3-tuple).

    Selects only (``&``, ``|``, conditional values), no branch: a loop over cases
    calling it can run several cases at once.
    """
    zero = like(D4, 0.0)
    degenerate = np.isfinite(D3) & (not (D3 > like(D3, 0.0)))
    overflow = not (
        np.isfinite(D3)
        & np.isfinite(B1)
        & np.isfinite(B2)
        & np.isfinite(D4)
        & finite3(v1)
        & finite3(v2)
        & finite3(n)
    )
    if has_root:  # a compile-time constant
        overflow = overflow | ((not np.isfinite(sqrt_D4)) & (D4 >= zero))
    overflow = overflow & (not degenerate)
    status = (OVERFLOW if overflow else 0) | (DEGENERATE if degenerate else 0)
    status = status | (NO_REAL if (not overflow) & (not degenerate) & (D4 < zero) else 0)
    if has_root:
        root = sqrt_D4 if D4 > zero else zero
    else:
        root = np.sqrt(nonneg_max(D4))
    mB1 = -B1
    f0, f1, f2 = mB1 * v1[0] + B2 * v2[0], mB1 * v1[1] + B2 * v2[1], mB1 * v1[2] + B2 * v2[2]
    l0, l1, l2 = root * n[0], root * n[1], root * n[2]
    upper = (p1[0] + (f0 + l0) / D3, p1[1] + (f1 + l1) / D3, p1[2] + (f2 + l2) / D3)
    lower = (p1[0] + (f0 - l0) / D3, p1[1] + (f1 - l1) / D3, p1[2] + (f2 - l2) / D3)
    return status, upper, lower


#: Cases per block of a block kernel: its rows stay in the first-level cache.
BLOCK = 256


@inline_kernel
def row(r: int, c: int) -> Any:
    """Index of row r, case c of a block (W[r · BLOCK + c]): unsigned, so that no
    negative-index wraparound is compiled in and every address is the loop's affine
    function of c (the compiler then proves that writes never meet reads)."""
    return np.uint64(r * BLOCK + c)


@kernel
def to_block(stations: Any, ranges: Any, start: int, count: int, W: Any) -> None:
    """Cases start.. start+count into a block: rows 3s..3s+2 station s, 9..11 ranges."""
    for c in range(count):
        for s in range(3):
            for m in range(3):
                W[row(3 * s + m, c)] = stations[start + c, s, m]
            W[row(9 + s, c)] = ranges[start + c, s]


@kernel
def from_block(W: Any, F: Any, start: int, count: int, upper: Any, lower: Any, status: Any) -> None:
    """A block's answers (rows 12..14 upper, 15..17 lower, flags F) into the batch."""
    for c in range(count):
        for m in range(3):
            upper[start + c, m] = W[row(12 + m, c)]
            lower[start + c, m] = W[row(15 + m, c)]
        status[start + c] = F[c]


@inline_kernel
def block_station(W: Any, s: int, c: int) -> Any:
    """Station s of case c of a block, as a 3-tuple."""
    return (W[row(3 * s, c)], W[row(3 * s + 1, c)], W[row(3 * s + 2, c)])


@inline_kernel
def to_rows(W: Any, c: int, upper: Any, lower: Any) -> None:
    """Both branches of case c into the block's answer rows."""
    W[row(12, c)], W[row(13, c)], W[row(14, c)] = upper
    W[row(15, c)], W[row(16, c)], W[row(17, c)] = lower


def rebind(fn: Any, name: str, compile: Any = kernel, **names: Any) -> Any:
    """``fn``'s code compiled with some of its global names bound to other objects.

    How one algorithm is compiled over several arithmetics or block kernels: the copy
    has its own name, so that no on-disk cache entry is shared between bindings.

    Parameters
    ----------
    fn : function
        Python source of a kernel.
    name : str
        The copy's name.
    compile : callable
        :func:`roundoff.kernels.jit.kernel` or ``inline_kernel``.
    **names
        Global names of ``fn`` and what they mean in the copy.

    Returns
    -------
    numba dispatcher
    """
    scope = dict(fn.__globals__)
    scope.update(names)
    copy = types.FunctionType(fn.__code__, scope, name)
    copy.__qualname__ = name
    return compile(copy)


#: The block kernel :func:`block_driver` calls, bound by :func:`drive`.
block: Any = None


def block_driver(stations: Any, ranges: Any, upper: Any, lower: Any, status: Any) -> None:
    """Run a block kernel ``block(W, F, U, count)`` over a batch, BLOCK cases at a time.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
        In one float dtype.
    upper, lower : ndarray, shape (N, 3)
        Written: both branches.
    status : ndarray of uint8, shape (N,)
        Written: the flags.
    """
    n = stations.shape[0]
    W = np.empty(18 * BLOCK, dtype=stations.dtype)
    F = np.empty(BLOCK, dtype=np.uint8)
    U = np.empty(BLOCK, dtype=np.uint8)
    for start in range(0, n, BLOCK):
        count = min(BLOCK, n - start)
        to_block(stations, ranges, start, count, W)
        block(W, F, U, count)
        from_block(W, F, start, count, upper, lower, status)


def drive(block_kernel: Any, name: str) -> Any:
    """:func:`block_driver` compiled over a block kernel.

    Parameters
    ----------
    block_kernel : numba dispatcher
        ``block(W, F, U, count)``.
    name : str
        The compiled loop's name.

    Returns
    -------
    numba dispatcher
        ``loop(stations, ranges, upper, lower, status)``.
    """
    return rebind(block_driver, name, block=block_kernel)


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


def run_fused(
    driver: Any, stations: FloatArray, ranges: FloatArray, decisive: float
) -> tuple[MethodOutput, npt.NDArray[np.bool_]]:
    """Run a fused driver (:mod:`._fused`) over a batch.

    Parameters
    ----------
    driver : numba dispatcher
        ``driver(stations, ranges, decisive, upper, lower, status, slow)``.
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
        In the data dtype, which is the compute dtype.
    decisive : float
        :func:`roundoff.core.solution.decisive_length` of the method.

    Returns
    -------
    out : MethodOutput
        Finished branches and flags where ``slow`` is False.
    slow : ndarray of bool, shape (N,)
        The cases the general path must evaluate.
    """
    st = writable(stations)
    rg = writable(ranges)
    n = st.shape[0]
    upper = np.empty((n, 3), dtype=st.dtype)
    lower = np.empty((n, 3), dtype=st.dtype)
    status = np.empty(n, dtype=np.uint8)
    slow = np.empty(n, dtype=np.bool_)
    with np.errstate(all="ignore"):
        driver(st, rg, st.dtype.type(decisive), upper, lower, status, slow)
    return MethodOutput(upper, lower, status), slow
