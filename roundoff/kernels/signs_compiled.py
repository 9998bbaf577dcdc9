"""The float filter of :func:`roundoff.kernels.signs.exactly_degenerate`, compiled: per
case, whether some component of (p2 - p1) × (p3 - p1) is certainly nonzero (the same
operations, bound and thresholds as ``signs._cross_component_certain``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.kernels.jit import half_eps, inline_kernel, kernel, like, tiny, writable


@inline_kernel
def component_certain(xi0: Any, xi1: Any, xi2: Any, xj0: Any, xj1: Any, xj2: Any) -> bool:
    """Whether (x_i1 - x_i0)(x_j2 - x_j0) - (x_j1 - x_j0)(x_i2 - x_i0), a component of
    (p2 - p1) × (p3 - p1) from coordinates i and j of the three stations, is certainly
    nonzero (no branch: a loop calling it runs several cases at once).

    Parameters
    ----------
    xi0, xi1, xi2 : float32 or float64
        Coordinate i of p1, p2, p3.
    xj0, xj1, xj2 : float32 or float64
        Coordinate j of p1, p2, p3.

    Returns
    -------
    bool
        True where the float value's magnitude exceeds its rigorous error bound.
    """
    value = (xi1 - xi0) * (xj2 - xj0) - (xj1 - xj0) * (xi2 - xi0)
    m = (abs(xi1) + abs(xi0)) * (abs(xj2) + abs(xj0)) + (abs(xj1) + abs(xj0)) * (
        abs(xi2) + abs(xi0)
    )
    bound = like(m, 8.0) * half_eps(m) * m
    return (abs(value) > bound) & (m > tiny(m) * like(m, 2.0**60)) & np.isfinite(m)


@inline_kernel
def _component_certain(s: Any, c: int, i: int, j: int) -> bool:
    return component_certain(s[c, 0, i], s[c, 1, i], s[c, 2, i], s[c, 0, j], s[c, 1, j], s[c, 2, j])


@kernel
def _loop(s: Any, out: Any) -> None:
    for c in range(s.shape[0]):
        out[c] = (
            _component_certain(s, c, 0, 1)
            | _component_certain(s, c, 1, 2)
            | _component_certain(s, c, 2, 0)
        )


def certainly_not_collinear(stations: Any) -> Any:
    """Where the float filter proves the three stations not collinear.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        float32 or float64 (the filter runs in their dtype).

    Returns
    -------
    ndarray of bool, shape (N,)
        True where some cross component is certainly nonzero; the other cases go to
        the exact integer test.
    """
    st = writable(stations)
    out = np.empty(st.shape[0], dtype=np.bool_)
    with np.errstate(all="ignore"):
        _loop(st, out)
    return out
