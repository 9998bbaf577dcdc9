"""``trilaterate``: the one entry point of every evaluation."""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.core.contract import positive_nans
from roundoff.core.dtypes import float_dtype
from roundoff.core.inputs import Batch, flagged, shaped
from roundoff.core.solution import Solution, decisive_length, finish, underflow_risk
from roundoff.core.status import Status
from roundoff.kernels.signs import exactly_degenerate
from roundoff.methods import Method, MethodOutput, get_method
from roundoff.methods.registry import kernel_for, load_fused

#: The evaluation used when none is named: the one the committed report recommends
#: for general use (float64, overall); tests/test_report.py keeps the two consistent.
DEFAULT_METHOD = "compensated"

#: Cases per chunk: small enough for the intermediates to stay in cache.
CHUNK = 1 << 14


def evaluate_batch(
    method: Method, stations: np.ndarray[Any, Any], ranges: np.ndarray[Any, Any]
) -> MethodOutput:
    """Run a method over N cases in cache-sized chunks, floating-point warnings off.

    Parameters
    ----------
    method : Method
        A registered evaluation.
    stations : ndarray, shape (N, 3, 3)
        In the compute dtype.
    ranges : ndarray, shape (N, 3)
        In the compute dtype.

    Returns
    -------
    MethodOutput
        The method's branches and flags; cases whose lengths are too small for the
        method's degree (:class:`roundoff.methods.Method`) get UNDERFLOW instead.
    """
    n = stations.shape[0]
    parts: list[MethodOutput] = []
    # A compiled kernel keeps each case in registers: no chunks needed to stay in cache.
    chunk = max(n, 1) if method.reference is not None else CHUNK
    with np.errstate(all="ignore"):
        for start in range(0, max(n, 1), chunk):
            sl = slice(start, start + chunk)
            out = method.evaluate(stations[sl], ranges[sl])
            if method.degree > 0:
                out = _flag_underflow(out, stations[sl], ranges[sl], method.degree)
            parts.append(out)
    if len(parts) == 1:
        return parts[0]
    return MethodOutput(
        np.concatenate([p.upper for p in parts]),
        np.concatenate([p.lower for p in parts]),
        np.concatenate([p.status for p in parts]),
    )


def _flag_underflow(
    out: MethodOutput, stations: np.ndarray[Any, Any], ranges: np.ndarray[Any, Any], degree: int
) -> MethodOutput:
    # Whatever the method concluded there (an answer, the foot point, degenerate
    # stations from a D3 that underflowed to 0) rests on intermediates below the
    # normal range. Exactly degenerate stations keep their own flag (``trilaterate``).
    tiny = underflow_risk(stations, ranges, degree, stations.dtype)
    if not tiny.any():
        return out
    status = out.status.copy()
    status[tiny] = int(Status.UNDERFLOW)
    return MethodOutput(out.upper, out.lower, status)


def trilaterate(
    stations: Any,
    ranges: Any,
    *,
    method: str | Method = DEFAULT_METHOD,
    dtype: Any = "float64",
    compute_dtype: Any | None = None,
) -> Solution:
    """Locate p4 from its ranges to three stations; both mirror solutions.

    Parameters
    ----------
    stations : array-like, shape (..., 3, 3)
        Rows p1, p2, p3 (any length unit).
    ranges : array-like, shape (..., 3)
        r1, r2, r3 (same unit). Batch shapes broadcast.
    method : str
        A name from :func:`roundoff.method_names`.
    dtype : float32 or float64
        Data precision: inputs are rounded to it, outputs are in it.
    compute_dtype : float32 or float64, optional
        Precision of every intermediate (default ``dtype``).

    Returns
    -------
    Solution
        ``upper``/``lower`` (..., 3) in ``dtype`` and ``status`` (...) flags.

    Examples
    --------
    >>> import numpy as np, roundoff
    >>> st = [[0, 0, 0], [4, 0, 0], [0, 4, 0]]
    >>> sol = roundoff.trilaterate(st, np.sqrt([17.0, 17.0, 17.0]) )
    >>> np.round(sol.upper, 12).tolist(), int(sol.status)
    ([2.0, 2.0, 3.0], 0)
    """
    m = get_method(method)
    dt = float_dtype(dtype, argument="dtype")
    cdt = dt if compute_dtype is None else float_dtype(compute_dtype, argument="compute_dtype")
    st, rg, shape = shaped(stations, ranges)
    # The one pass once its kernel is compiled; the general path (the numpy form while
    # the kernels compile in the background) gives the same bits.
    one_pass = (
        load_fused(m)
        if st.dtype == rg.dtype == dt == cdt
        and m.reference is not None
        and kernel_for(m.name, dt) is not None
        else None
    )
    if one_pass is None:
        return _general(m, st, rg, shape, dt, cdt)
    out, slow = one_pass(st, rg, decisive_length(m.degree, cdt))
    positive_nans(out.upper, out.lower)  # as the general path's
    if slow.any():
        # Cases the one pass does not decide by their own floats: the general path,
        # case by case the same rules (tests/test_compiled.py).
        rows = np.flatnonzero(slow)
        rest = _general(m, st[rows], rg[rows], (rows.size,), dt, cdt)
        out.upper[rows], out.lower[rows], out.status[rows] = rest.upper, rest.lower, rest.status
    return Solution(
        out.upper.reshape(*shape, 3),
        out.lower.reshape(*shape, 3),
        out.status.reshape(shape),
        m.name,
        dt,
        cdt,
    )


def _general(
    m: Method,
    st: np.ndarray[Any, Any],
    rg: np.ndarray[Any, Any],
    shape: tuple[int, ...],
    dt: np.dtype[Any],
    cdt: np.dtype[Any],
) -> Solution:
    """trilaterate's general path: flag the input, evaluate, finish (any dtypes)."""
    batch = flagged(st, rg, shape, dt)
    out = evaluate_batch(
        m, batch.stations.astype(cdt, copy=False), batch.ranges.astype(cdt, copy=False)
    )
    return finish(out, input_status(batch), dt, batch.batch_shape, m.name, cdt)


def input_status(batch: Batch) -> np.ndarray[Any, np.dtype[np.uint8]]:
    """Flags decided by the input alone, for every method alike.

    Parameters
    ----------
    batch : Batch
        Checked inputs (:func:`roundoff.core.inputs.prepare`).

    Returns
    -------
    ndarray of uint8, shape (N,)
        INVALID_INPUT and OVERFLOW from checking; DEGENERATE_STATIONS where the
        stations as rounded to the data dtype are exactly collinear or coincident.
    """
    status = batch.status.copy()
    if not status.any():
        status[exactly_degenerate(batch.stations)] = int(Status.DEGENERATE_STATIONS)
        return status
    fine = status == 0
    degenerate = exactly_degenerate(batch.stations[fine])
    status[np.flatnonzero(fine)[degenerate]] = int(Status.DEGENERATE_STATIONS)
    return status
