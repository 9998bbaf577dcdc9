"""The two working precisions and their unit roundoffs (docs/metrics.md#precisions)."""

from __future__ import annotations

from typing import Any

import numpy as np

#: Accepted spellings are anything ``numpy.dtype`` understands for these two.
FLOAT_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))

#: The three precision schemes under study: label → (data dtype, compute dtype).
PRECISIONS: dict[str, tuple[str, str]] = {
    "float32": ("float32", "float32"),
    "float64": ("float64", "float64"),
    "mixed": ("float32", "float64"),
}

#: Bits of each scheme's data precision (the significand of its data dtype): errors are
#: counted in units of the data dtype, so "mixed" answers are judged on 24 bits.
PRECISION_BITS: dict[str, float] = {
    label: float(np.finfo(np.dtype(data)).nmant + 1) for label, (data, _) in PRECISIONS.items()
}


def float_dtype(value: Any, *, argument: str) -> np.dtype[np.floating[Any]]:
    """Parse a dtype argument as float32 or float64.

    Parameters
    ----------
    value : dtype-like
        Anything ``numpy.dtype`` understands for float32 or float64 (not None).
    argument : str
        The argument's name, for the error message.

    Returns
    -------
    numpy.dtype
        float32 or float64; TypeError for None or a non-dtype, ValueError for any
        other dtype, both naming ``argument``.
    """
    if value is None:
        # np.dtype(None) is float64: a missing dtype must not pass for a chosen one.
        raise TypeError(f"{argument} must be float32 or float64, got None")
    try:
        dt = np.dtype(value)
    except TypeError as exc:
        raise TypeError(f"{argument} must be float32 or float64, got {value!r}") from exc
    if dt not in FLOAT_DTYPES:
        raise ValueError(f"{argument} must be float32 or float64, got {dt}")
    return dt


def unit_roundoff(dtype: Any) -> float:
    """The unit roundoff u of a dtype: half its machine epsilon.

    Parameters
    ----------
    dtype : float32 or float64

    Returns
    -------
    float
        2^-24 for float32, 2^-53 for float64.
    """
    dt = float_dtype(dtype, argument="dtype")
    return float(np.finfo(dt).eps) / 2.0


def precision_label(dtype: Any, compute_dtype: Any | None = None) -> str:
    """The precision scheme of a data and a compute dtype.

    Parameters
    ----------
    dtype : float32 or float64
        The data dtype.
    compute_dtype : float32 or float64, optional
        The compute dtype (default ``dtype``).

    Returns
    -------
    str
        "float32", "float64" or "mixed" (float32 data evaluated in float64).
    """
    dt = float_dtype(dtype, argument="dtype")
    cdt = dt if compute_dtype is None else float_dtype(compute_dtype, argument="compute_dtype")
    if dt == cdt:
        return str(dt)
    return "mixed" if (dt, cdt) == FLOAT_DTYPES else f"{dt}/{cdt}"
