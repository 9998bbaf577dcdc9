"""``certified`` compiled: the frame algorithm over double words with a running error bound
(:mod:`._certified`), for float32 data the float64 stage in the same loop, the exact
evaluation where neither bound can decide."""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.kernels.jit import inline_kernel, kernel, like, tiny, writable
from roundoff.methods.compiled import _certified
from roundoff.methods.compiled._frame import compile_over, exponent_below_one, pow2
from roundoff.methods.compiled._shared import BLOCK, from_block, row, run, to_block

_, block = compile_over(_certified, "certified_loop")
#: The largest float32, as a float64 (a float64 answer beyond it has no float32 rounding
#: the fast paths can give).
FLOAT32_MAX = float(np.finfo(np.float32).max)
#: :data:`roundoff.truth.float32.FLOAT32_OVERFLOW_MIDPOINT`.
FLOAT32_OVERFLOW_MIDPOINT = 2.0**128 - 2.0**103


@inline_kernel
def screened(W: Any, c: int) -> bool:
    """Whether case c of a block is outside the bound's cover
    (:func:`roundoff.methods.certified.screened`, case by case).

    Parameters
    ----------
    W : ndarray
        The block (:mod:`._shared`'s layout), inputs in rows 0..11.
    c : int
        The case.

    Returns
    -------
    bool
    """
    zero = like(W[row(0, c)], 0.0)
    inf = like(W[row(0, c)], np.inf)
    finite = True
    negative = False
    big = zero
    smallest = inf
    for k in range(12):
        v = W[row(k, c)]
        finite = finite & np.isfinite(v)
        a = abs(v)
        big = max(big, a)
        smallest = min(smallest, a if a > zero else inf)
    for k in range(9, 12):
        negative = negative | (W[row(k, c)] < zero)
    f1 = pow2(exponent_below_one(big), big)
    scaled = (smallest * f1[0]) * f1[1]
    return (not finite) | negative | (scaled < like(big, 4.0) * tiny(big))


@kernel
def loop(stations: Any, ranges: Any, upper: Any, lower: Any, status: Any, undecided: Any) -> None:
    """The certified fast path over a batch, BLOCK cases at a time.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
        In one float dtype (C order, writable).
    upper, lower : ndarray, shape (N, 3)
        Written: both branches (correct where ``undecided`` is False).
    status : ndarray of uint8, shape (N,)
        Written: the flags.
    undecided : ndarray of bool, shape (N,)
        Written: the cases the exact evaluation must answer.
    """
    n = stations.shape[0]
    W = np.empty(18 * BLOCK, dtype=stations.dtype)
    F = np.empty(BLOCK, dtype=np.uint8)
    U = np.empty(BLOCK, dtype=np.uint8)
    for start in range(0, n, BLOCK):
        count = min(BLOCK, n - start)
        to_block(stations, ranges, start, count, W)
        block(W, F, U, count)
        for c in range(count):
            undecided[start + c] = unproven(W, U, c)
        from_block(W, F, start, count, upper, lower, status)


@inline_kernel
def unproven(W: Any, U: Any, c: int) -> bool:
    """Whether the bound leaves case c of a block to a later stage: it could not decide,
    a branch is NaN, or the input is outside the bound's cover (:func:`screened`).

    Parameters
    ----------
    W : ndarray
        The block after the block kernel ran (answers in rows 12..17).
    U : ndarray of uint8
        The block kernel's undecided flags.
    c : int
        The case.

    Returns
    -------
    bool
    """
    lost = False
    for k in range(12, 18):
        lost = lost | np.isnan(W[row(k, c)])
    return (U[c] != 0) | lost | screened(W, c)


@kernel
def on_float32_midpoint(hi: Any) -> bool:
    """Whether a float64 value is exactly halfway between two float32 numbers
    (:func:`roundoff.truth.float32.on_float32_midpoint`, one value).

    Parameters
    ----------
    hi : float64

    Returns
    -------
    bool
    """
    if not abs(hi) <= FLOAT32_MAX:
        # Beyond float32's range (not converted: the cast would overflow) the one
        # midpoint is the overflow threshold.
        return abs(hi) == FLOAT32_OVERFLOW_MIDPOINT
    r = np.float32(hi)
    diff = hi - np.float64(r)
    toward = np.nextafter(r, np.float32(np.inf) if diff > 0 else np.float32(-np.inf))
    return (diff != 0) & (abs(diff) * 2 == abs(np.float64(toward) - np.float64(r)))


@kernel
def loop_float32(
    stations: Any, ranges: Any, upper: Any, lower: Any, status: Any, undecided: Any, left: Any
) -> None:
    """The float32 fast path over a batch and, in the same loop, the float64 stage for the
    cases it leaves (:func:`roundoff.methods.certified.through_float64`, case by case):
    each block's undecided cases converted exactly to float64 and run through the float64
    fast path; a proven answer that is no float32 midpoint and inside float32's range is
    rounded to float32.

    Parameters
    ----------
    stations : ndarray of float32, shape (N, 3, 3)
    ranges : ndarray of float32, shape (N, 3)
        C order, writable.
    upper, lower : ndarray of float32, shape (N, 3)
    status : ndarray of uint8, shape (N,)
        Written: the answers (correct where ``left`` is False).
    undecided : ndarray of bool, shape (N,)
        Written: the cases the float32 fast path left.
    left : ndarray of bool, shape (N,)
        Written: the cases the float64 stage left too (for the exact evaluation).
    """
    n = stations.shape[0]
    W = np.empty(18 * BLOCK, dtype=stations.dtype)
    F = np.empty(BLOCK, dtype=np.uint8)
    U = np.empty(BLOCK, dtype=np.uint8)
    W64 = np.empty(18 * BLOCK, dtype=np.float64)
    F64 = np.empty(BLOCK, dtype=np.uint8)
    U64 = np.empty(BLOCK, dtype=np.uint8)
    which = np.empty(BLOCK, dtype=np.int64)
    for start in range(0, n, BLOCK):
        count = min(BLOCK, n - start)
        to_block(stations, ranges, start, count, W)
        block(W, F, U, count)
        m = 0
        for c in range(count):
            out = unproven(W, U, c)
            undecided[start + c] = out
            left[start + c] = out
            if out:
                # From the batch, not the block: the block's input rows are its own.
                for s in range(3):
                    for j in range(3):
                        W64[row(3 * s + j, m)] = np.float64(stations[start + c, s, j])
                    W64[row(9 + s, m)] = np.float64(ranges[start + c, s])
                which[m] = start + c
                m += 1
        from_block(W, F, start, count, upper, lower, status)
        if m == 0:
            continue
        block(W64, F64, U64, m)
        for j in range(m):
            bad = unproven(W64, U64, j)
            for k in range(12, 18):
                v = W64[row(k, j)]
                # Only a value inside float32's range is converted (the midpoint test
                # narrows it).
                inside = abs(v) <= FLOAT32_MAX
                bad = bad or not inside or on_float32_midpoint(v)
            if bad:
                continue
            i = which[j]
            for k in range(3):
                upper[i, k] = np.float32(W64[row(12 + k, j)])
                lower[i, k] = np.float32(W64[row(15 + k, j)])
            status[i] = F64[j]
            left[i] = False


def staged(stations: FloatArray, ranges: FloatArray) -> tuple[MethodOutput, Any, Any]:
    """:func:`roundoff.methods.certified.staged` compiled (bit for bit): the fast path of
    the batch's dtype, and for float32 data the float64 stage in the same loop.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
        In the compute dtype.

    Returns
    -------
    out : MethodOutput
        Correct except in the rows left.
    undecided : ndarray of bool, shape (N,)
        The cases the first fast path left.
    left : ndarray of int
        The cases left to the exact evaluation.
    """
    if stations.dtype != np.float32:
        out, undecided = evaluate_marked(stations, ranges)
        return out, undecided, np.flatnonzero(undecided)
    st = writable(stations)
    rg = writable(ranges)
    undecided = np.zeros(st.shape[0], dtype=np.bool_)
    left = np.zeros(st.shape[0], dtype=np.bool_)
    out = run(lambda s, r, u, lo, f: loop_float32(s, r, u, lo, f, undecided, left), st, rg)
    return out, undecided, np.flatnonzero(left)


def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches correctly rounded and the exact status, compiled.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    MethodOutput
        Bit for bit :func:`roundoff.methods.certified.evaluate`'s.
    """
    from roundoff.methods.certified import exact_answers

    out, _, left = staged(stations, ranges)
    return exact_answers(stations, ranges, out, left)


def evaluate_marked(stations: FloatArray, ranges: FloatArray) -> tuple[MethodOutput, Any]:
    """The compiled fast path and its undecided cases
    (:func:`roundoff.methods.certified.evaluate_marked`'s, bit for bit).

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)

    Returns
    -------
    out : MethodOutput
    undecided : ndarray of bool, shape (N,)
    """
    st = writable(stations)
    rg = writable(ranges)
    undecided = np.zeros(st.shape[0], dtype=np.bool_)
    out = run(lambda s, r, u, lo, f: loop(s, r, u, lo, f, undecided), st, rg)
    return out, undecided
