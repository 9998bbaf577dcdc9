"""The result type of every evaluation, and the one place statuses are finished."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core import portable
from roundoff.core.contract import FloatArray, MethodOutput, positive_nans
from roundoff.core.dtypes import precision_label
from roundoff.core.status import NO_ANSWER, Status


@dataclass(frozen=True)
class Solution:
    """Both solutions of a batch of trilateration problems.

    upper, lower: (..., 3) arrays of ``dtype``: the solution on the side of the
    base plane that v1 × v2 points to, and the mirror one
    (docs/math.md#formula-12-and-the-branch-order).
    status: (...) uint8 flags of :class:`roundoff.Status`. ``method``,
    ``dtype`` and ``compute_dtype`` say what produced it.
    """

    upper: FloatArray
    lower: FloatArray
    status: npt.NDArray[np.uint8]
    method: str
    dtype: np.dtype[np.floating[Any]]
    compute_dtype: np.dtype[np.floating[Any]]

    @property
    def precision(self) -> str:
        """ "float32", "float64" or "mixed"."""
        return precision_label(self.dtype, self.compute_dtype)

    @property
    def ok(self) -> npt.NDArray[np.bool_]:
        """True where the status is OK."""
        return self.status == 0


def decisive_length(degree: int, compute_dtype: np.dtype[Any]) -> float:
    """The length from which a case's largest range rules underflow out.

    Parameters
    ----------
    degree : int
        Degree in lengths of the evaluation's highest-degree intermediate (0: none).
    compute_dtype : numpy.dtype
        The dtype it computes in.

    Returns
    -------
    float
        2^ceil(limit / degree), limit = log2(tiny / u) of ``compute_dtype`` (an integer):
        a range at least this long makes u · L^degree a normal number
        (:func:`underflow_risk`); 0 for degree 0.
    """
    if degree <= 0:
        return 0.0
    info = np.finfo(compute_dtype)
    limit = float(portable.log2(float(info.tiny)) - portable.log2(float(info.eps) / 2))
    return float(2.0 ** math.ceil(limit / degree))


def underflow_risk(
    stations: FloatArray, ranges: FloatArray, degree: int, compute_dtype: np.dtype[Any]
) -> npt.NDArray[np.bool_]:
    """Where an evaluation's intermediates of a given degree would underflow.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
    degree : int
        Degree in lengths of the evaluation's highest-degree intermediate.
    compute_dtype : numpy.dtype
        The dtype it computes in.

    Returns
    -------
    ndarray of bool, shape (N,)
        True where u · L^degree is below the smallest normal number of
        ``compute_dtype``, L the case's largest station separation (∞-norm) or
        range: there the answer would be lost to underflow without any NaN or inf.
    """
    info = np.finfo(compute_dtype)
    # An integer (log2 is exact on powers of two).
    limit = float(portable.log2(float(info.tiny)) - portable.log2(float(info.eps) / 2))
    # L ≥ the largest range: a range of at least 2^ceil(limit / degree) decides the case
    # at once (its log2 is exact), and only the others need the stations' spread.
    risk = np.zeros(ranges.shape[0], dtype=bool)
    if degree <= 0 or ranges.shape[0] == 0:
        return risk
    decisive = decisive_length(degree, compute_dtype)
    # One reduction decides the usual batch: every case has a decisive range.
    if ranges.min() >= decisive:
        return risk
    rmax = np.maximum(np.maximum(ranges[:, 0], ranges[:, 1]), ranges[:, 2])
    with np.errstate(invalid="ignore"):
        rest = np.flatnonzero(~(rmax >= decisive))
    if not rest.size:
        return risk
    # max_ij |p_i - p_j|_∞ is the largest per-coordinate spread of the three stations.
    st = stations[rest]
    a, b, c = st[:, 0], st[:, 1], st[:, 2]
    spread = np.maximum(np.maximum(a, b), c) - np.minimum(np.minimum(a, b), c)
    L = np.maximum(np.maximum(spread[:, 0], spread[:, 1]), spread[:, 2])
    L = np.maximum(L, rmax[rest]).astype(np.float64)
    with np.errstate(divide="ignore"):
        risk[rest] = degree * portable.log2(L) < limit
    return risk


def _rows_finite(a: FloatArray) -> npt.NDArray[np.bool_]:
    """Per row of an (N, 3) array: all entries finite (fast path through the row sum)."""
    with np.errstate(over="ignore", invalid="ignore"):
        ok = np.isfinite(a[:, 0] + a[:, 1] + a[:, 2])
    # A finite sum means finite entries; a non-finite one may be an overflowing sum.
    if not ok.all():
        bad = ~ok
        ok[bad] = np.isfinite(a[bad]).all(axis=1)
    return ok


def finish(
    out: MethodOutput,
    prior: npt.NDArray[np.uint8],
    dtype: np.dtype[np.floating[Any]],
    batch_shape: tuple[int, ...],
    method: str,
    compute_dtype: np.dtype[np.floating[Any]],
) -> Solution:
    """Merge input flags with the method's, flag overflow, cast, blank no-answers.

    A non-finite branch the method did not explain, or a finite branch that
    overflows the data dtype, is an OVERFLOW. Cases with DEGENERATE_STATIONS,
    INVALID_INPUT or OVERFLOW get NaN branches: never a silent number.

    Parameters
    ----------
    out : MethodOutput
        The evaluation's (N, 3) branches and (N,) flags, in ``compute_dtype``
        (TypeError if an intermediate was promoted).
    prior : ndarray of uint8, shape (N,)
        Flags from input checking; they take precedence.
    dtype, compute_dtype : numpy.dtype
        The data and compute dtypes.
    batch_shape : tuple of int
        The shape to give the result.
    method : str
        The evaluation's name.

    Returns
    -------
    Solution
        Branches (..., 3) in ``dtype`` and flags (...).
    """
    upper, lower, st = out
    for name, arr in (("upper", upper), ("lower", lower)):
        if arr.dtype != compute_dtype:
            raise TypeError(
                f"method {method!r} returned {name} in {arr.dtype}, expected {compute_dtype}: "
                "an intermediate was promoted"
            )
    # A case rejected on input was evaluated on a placeholder: keep its input flags only.
    status = np.where(prior != 0, prior, st).astype(prior.dtype) if prior.any() else st.copy()
    with np.errstate(over="ignore", invalid="ignore"):
        # The method's arrays are its own fresh results: no copy needed when dtypes agree.
        up = upper.astype(dtype, copy=False)
        lo = lower.astype(dtype, copy=False)
    with np.errstate(over="ignore", invalid="ignore"):
        # A finite sum has finite terms: one reduction each clears the usual batch.
        all_finite = bool(np.isfinite(up.sum()) and np.isfinite(lo.sum()))
    if not all_finite:
        finite = _rows_finite(up) & _rows_finite(lo)
        status[~finite & ((status & int(NO_ANSWER)) == 0)] |= int(Status.OVERFLOW)
        positive_nans(up, lo)
    blank = (status & int(NO_ANSWER)) != 0
    if blank.any():
        up[blank] = np.nan
        lo[blank] = np.nan
    return Solution(
        up.reshape(*batch_shape, 3),
        lo.reshape(*batch_shape, 3),
        status.reshape(batch_shape),
        method,
        dtype,
        compute_dtype,
    )
