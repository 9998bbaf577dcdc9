"""Vector helpers and the final assembly of formula (12), shared by the methods.

Inside a method, vectors are stored component-major, shape (3, N), so that
every arithmetic operation runs over contiguous memory; a scalar per case is
an (N,) array and broadcasts against them. Every helper keeps the dtype of
its array arguments: only Python scalars (weak under NEP 50) ever meet the
arrays, so a float32 evaluation stays in float32.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.core.status import Status, new_status


def split(
    stations: FloatArray, ranges: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """p1, p2, p3 as (3, N) arrays and the ranges as (3, N), from (N, 3, 3) and (N, 3)."""
    # .copy() (C order) rather than ascontiguousarray: it keeps array subclasses
    # (the counting arrays of roundoff.metrics.cost).
    P = np.moveaxis(stations, 0, -1).copy()  # (3 stations, 3 coords, N)
    R = ranges.T.copy()
    return P[0], P[1], P[2], R


def squared_distances(
    stations: FloatArray, ranges: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, tuple[FloatArray, ...]]:
    """p1, v1, v2 ((3, N)) and the six squared distances (s12, s13, s14, s23, s24, s34)."""
    p1, p2, p3, r = split(stations, ranges)
    v1 = p2 - p1
    v2 = p3 - p1
    v3 = p3 - p2
    s = (dot(v1, v1), dot(v2, v2), r[0] * r[0], dot(v3, v3), r[1] * r[1], r[2] * r[2])
    return p1, v1, v2, s


def dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """Per-case dot product of (3, N) vectors, summed left to right."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Per-case cross product of (3, N) vectors."""
    return np.stack(
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    )


def nonfinite(*arrays: npt.NDArray[Any]) -> npt.NDArray[np.bool_]:
    """True per case where any of the (N,) or (k, N) arrays is NaN or inf."""
    bad = np.zeros(arrays[0].shape[-1], dtype=bool)
    for a in arrays:
        fin = np.isfinite(a)
        bad |= ~(fin if fin.ndim == 1 else fin.all(axis=0))
    return bad


def output(upper: FloatArray, lower: FloatArray, status: npt.NDArray[np.uint8]) -> MethodOutput:
    """Pack (3, N) branches into the (N, 3) MethodOutput."""
    return MethodOutput(upper.T, lower.T, status)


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

    Vectors (3, N), scalars (N,). Decides the statuses from the evaluation's
    own quantities: D3 not positive → DEGENERATE_STATIONS; D4 < 0 →
    NO_REAL_SOLUTION (height 0, the foot point for both branches); a
    non-finite quantity → OVERFLOW. ``sqrt_D4`` may be given when the method
    has it more accurately than sqrt(D4) (Kahan's 6V).
    """
    status = new_status(D3.shape)
    # A finite, non-positive D3 means degenerate stations, whatever else failed.
    degenerate = np.isfinite(D3) & ~(D3 > 0)
    overflow = nonfinite(D3, B1, B2, D4, v1, v2, n)
    if sqrt_D4 is not None:
        overflow |= ~np.isfinite(sqrt_D4) & (D4 >= 0)
    overflow &= ~degenerate
    no_real = ~overflow & ~degenerate & (D4 < 0)
    status[overflow] |= int(Status.OVERFLOW)
    status[degenerate] |= int(Status.DEGENERATE_STATIONS)
    status[no_real] |= int(Status.NO_REAL_SOLUTION)

    root = np.sqrt(np.maximum(D4, 0)) if sqrt_D4 is None else np.where(D4 > 0, sqrt_D4, 0)
    foot = (-B1) * v1 + B2 * v2
    lift = root * n
    upper = p1 + (foot + lift) / D3
    lower = p1 + (foot - lift) / D3
    return output(upper, lower, status)
