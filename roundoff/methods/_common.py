"""Vector helpers and the final assembly of formula (12), shared by the methods.

Every helper keeps the dtype of its array arguments: only Python scalars
(which numpy treats as weak) ever meet the arrays, so a float32 evaluation
stays in float32.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.methods._registry import FloatArray, MethodOutput
from roundoff.status import Status, new_status


def split(stations: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """p1, p2, p3 as (N, 3) arrays from stations (N, 3, 3)."""
    return stations[:, 0, :], stations[:, 1, :], stations[:, 2, :]


def dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise dot product of (N, 3) arrays, summed left to right."""
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise cross product of (N, 3) arrays."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def nonfinite(*arrays: npt.NDArray[Any]) -> npt.NDArray[np.bool_]:
    """True where any of the (N,) or (N, k) arrays is NaN or inf."""
    bad = np.zeros(arrays[0].shape[0], dtype=bool)
    for a in arrays:
        fin = np.isfinite(a)
        bad |= ~(fin if fin.ndim == 1 else fin.all(axis=1))
    return bad


def assemble_formula12(
    p1: FloatArray,
    v1: FloatArray,
    v2: FloatArray,
    n: FloatArray,
    D3: FloatArray,
    B1: FloatArray,
    B2: FloatArray,
    D4: FloatArray,
    sqrt_D4: FloatArray | None = None,
) -> MethodOutput:
    """p4 = p1 + (-B1 v1 + B2 v2 ± sqrt(D4) (v1 × v2)) / D3  (Thomas & Ros, eq. 12).

    Decides the statuses from the evaluation's own quantities: D3 not
    positive → DEGENERATE_STATIONS; D4 < 0 → NO_REAL_SOLUTION (height 0, the
    foot point for both branches); a non-finite quantity → OVERFLOW.
    ``sqrt_D4`` may be given when the method has it more accurately than
    sqrt(D4) (Kahan's 6V).
    """
    status = new_status(D3.shape)
    overflow = nonfinite(D3, B1, B2, D4, v1, v2, n)
    if sqrt_D4 is not None:
        overflow |= ~np.isfinite(sqrt_D4) & (D4 >= 0)
    degenerate = ~overflow & ~(D3 > 0)
    no_real = ~overflow & ~degenerate & (D4 < 0)
    status[overflow] |= int(Status.OVERFLOW)
    status[degenerate] |= int(Status.DEGENERATE_STATIONS)
    status[no_real] |= int(Status.NO_REAL_SOLUTION)

    root = np.sqrt(np.maximum(D4, 0)) if sqrt_D4 is None else np.where(D4 > 0, sqrt_D4, 0)
    foot = (-B1)[:, None] * v1 + B2[:, None] * v2
    lift = root[:, None] * n
    inv = D3[:, None]
    upper = p1 + (foot + lift) / inv
    lower = p1 + (foot - lift) / inv
    return MethodOutput(upper, lower, status)
