"""Checking and rounding user input, once, for every evaluation and the truth."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core.dtypes import float_dtype
from roundoff.core.status import Status, new_status


@dataclass(frozen=True)
class Batch:
    """Validated input, flattened to N cases and rounded to the data dtype.

    stations: (N, 3, 3) and ranges: (N, 3), in ``dtype``; rows flagged in
    ``status`` (INVALID_INPUT, OVERFLOW) hold a harmless placeholder case so
    that evaluations never see NaN or inf that came from the input.
    """

    stations: npt.NDArray[np.floating[Any]]
    ranges: npt.NDArray[np.floating[Any]]
    status: npt.NDArray[np.uint8]
    batch_shape: tuple[int, ...]
    dtype: np.dtype[np.floating[Any]]


def _as_real_array(value: Any, argument: str) -> npt.NDArray[Any]:
    if isinstance(value, np.ma.MaskedArray):
        # np.asarray would drop the mask and use the hidden values: refuse instead.
        raise TypeError(
            f"{argument} is a masked array: fill it (e.g. .filled(np.nan)) or drop the masked "
            "rows first"
        )
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{argument} must be an array of real numbers: {exc}") from exc
    if arr.dtype.kind in "mM":
        raise TypeError(f"{argument} holds {arr.dtype} (times), not lengths")
    if arr.dtype == np.bool_ or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise TypeError(
            f"{argument} must hold real numbers (ints or floats), got dtype {arr.dtype}"
        )
    return arr


def _input_flags(
    st: npt.NDArray[Any], rg: npt.NDArray[Any], st_r: npt.NDArray[Any], rg_r: npt.NDArray[Any]
) -> npt.NDArray[np.uint8]:
    """Per case: INVALID_INPUT (NaN, inf or a negative range as given) or OVERFLOW (finite
    as given, not finite once rounded to the data dtype), for (N, k, 3) and (N, k)."""
    finite_in = np.isfinite(st).all(axis=(1, 2)) & np.isfinite(rg).all(axis=1)
    invalid = ~finite_in | (rg < 0).any(axis=1)
    finite_out = np.isfinite(st_r).all(axis=(1, 2)) & np.isfinite(rg_r).all(axis=1)
    status = new_status((st.shape[0],))
    status[invalid] |= int(Status.INVALID_INPUT)
    status[~invalid & ~finite_out] |= int(Status.OVERFLOW)
    return status


def _nothing_to_flag(st_r: npt.NDArray[Any] | None, rg_r: npt.NDArray[Any]) -> bool:
    """The fast path of input checking: three reductions, no temporary array, show that
    every value is finite and no range negative. A finite sum has finite terms; a sum
    that overflows (or a NaN minimum) only sends the batch to the per-case checks."""
    if rg_r.size == 0:
        return True
    with np.errstate(over="ignore", invalid="ignore"):
        finite = st_r is None or np.isfinite(st_r.sum())
        return bool(finite and np.isfinite(rg_r.sum()) and rg_r.min() >= 0)


def _batch_shape(st: npt.NDArray[Any], rg: npt.NDArray[Any]) -> tuple[int, ...]:
    """The broadcast batch shape of stations (..., k, 3) and ranges (..., k)."""
    try:
        return tuple(np.broadcast_shapes(st.shape[:-2], rg.shape[:-1]))
    except ValueError as exc:
        raise ValueError(
            f"batch shapes of stations {st.shape[:-2]} and ranges {rg.shape[:-1]} do not broadcast"
        ) from exc


# A unit right triangle and a point above it: evaluates cleanly in every method.
_PLACEHOLDER_STATIONS = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
_PLACEHOLDER_RANGES = np.array([1.0, 2.0**0.5, 2.0**0.5])


def shaped(
    stations: Any, ranges: Any
) -> tuple[npt.NDArray[Any], npt.NDArray[Any], tuple[int, ...]]:
    """Check shapes and types, broadcast and flatten (no rounding, no value checked).

    Parameters
    ----------
    stations : array-like, shape (..., 3, 3)
        Rows p1, p2, p3 (any length unit).
    ranges : array-like, shape (..., 3)
        r1, r2, r3 (same unit); the batch shapes broadcast against each other.

    Returns
    -------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
        In their own dtypes, N = prod(batch shape).
    batch_shape : tuple of int
        Malformed shapes or types raise ValueError or TypeError naming the argument.
    """
    st = _as_real_array(stations, "stations")
    rg = _as_real_array(ranges, "ranges")
    if st.ndim < 2 or st.shape[-2:] != (3, 3):
        raise ValueError(f"stations must have shape (..., 3, 3), got {st.shape}")
    if rg.ndim < 1 or rg.shape[-1] != 3:
        raise ValueError(f"ranges must have shape (..., 3), got {rg.shape}")
    batch_shape = _batch_shape(st, rg)
    # Broadcast only where needed: a broadcast view is read-only, and the compiled
    # kernels would copy it (or need a second compiled form for read-only arrays).
    if st.shape[:-2] != batch_shape:
        st = np.broadcast_to(st, (*batch_shape, 3, 3))
    if rg.shape[:-1] != batch_shape:
        rg = np.broadcast_to(rg, (*batch_shape, 3))
    return st.reshape(-1, 3, 3), rg.reshape(-1, 3), tuple(batch_shape)


def prepare(stations: Any, ranges: Any, dtype: Any) -> Batch:
    """Check shapes and types, broadcast, round to ``dtype`` and flag bad cases.

    Parameters
    ----------
    stations : array-like, shape (..., 3, 3)
        Rows p1, p2, p3 (any length unit).
    ranges : array-like, shape (..., 3)
        r1, r2, r3 (same unit); the batch shapes broadcast against each other.
    dtype : float32 or float64
        The data dtype the inputs are rounded to.

    Returns
    -------
    Batch
        N = prod(batch shape) cases flattened to (N, 3, 3) and (N, 3), and their
        (N,) flags: INVALID_INPUT (NaN, inf, negative range), OVERFLOW (a value
        beyond ``dtype``'s range). Malformed shapes or types raise ValueError or
        TypeError naming the argument.
    """
    dt = float_dtype(dtype, argument="dtype")
    st, rg, batch_shape = shaped(stations, ranges)
    return flagged(st, rg, batch_shape, dt)


def flagged(
    st: npt.NDArray[Any], rg: npt.NDArray[Any], batch_shape: tuple[int, ...], dtype: Any
) -> Batch:
    """Round flattened input (:func:`shaped`) to ``dtype`` and flag bad cases.

    Parameters
    ----------
    st : ndarray, shape (N, 3, 3)
    rg : ndarray, shape (N, 3)
        As :func:`shaped` returns them.
    batch_shape : tuple of int
        The batch shape.
    dtype : float32 or float64
        The data dtype.

    Returns
    -------
    Batch
        As :func:`prepare`.
    """
    dt = float_dtype(dtype, argument="dtype")
    with np.errstate(over="ignore", invalid="ignore"):
        # Rounding to the data dtype is the one place where a finite input may
        # become inf: that is an overflow, not an invalid input.
        st_r = st.astype(dt, copy=False)
        rg_r = rg.astype(dt, copy=False)
    n = st_r.shape[0]
    status = new_status((n,))
    if _nothing_to_flag(st_r, rg_r):
        return Batch(st_r, rg_r, status, tuple(batch_shape), dt)
    status = _input_flags(st, rg, st_r, rg_r)
    bad = status != 0
    st_r = st_r.copy()
    rg_r = rg_r.copy()
    st_r[bad] = _PLACEHOLDER_STATIONS.astype(dt)
    rg_r[bad] = _PLACEHOLDER_RANGES.astype(dt)
    return Batch(st_r, rg_r, status, tuple(batch_shape), dt)


def prepare_ranges(
    ranges: Any, dtype: Any
) -> tuple[npt.NDArray[np.floating[Any]], npt.NDArray[np.uint8], tuple[int, ...]]:
    """Check and round range triples alone, for fixed stations (tracking).

    Parameters
    ----------
    ranges : array-like, shape (..., 3)
        r1, r2, r3 of each fix.
    dtype : float32 or float64
        The data dtype.

    Returns
    -------
    ranges : ndarray, shape (N, 3)
        In ``dtype``.
    status : ndarray of uint8, shape (N,)
        Flags by the rules of :func:`prepare`.
    batch_shape : tuple of int
        The batch shape ``...``.
    """
    dt = float_dtype(dtype, argument="dtype")
    rg = _as_real_array(ranges, "ranges")
    if rg.ndim < 1 or rg.shape[-1] != 3:
        raise ValueError(f"ranges must have shape (..., 3), got {rg.shape}")
    shape = rg.shape[:-1]
    rg = rg.reshape(-1, 3)
    with np.errstate(over="ignore", invalid="ignore"):
        rg_r = rg.astype(dt, copy=False)
    status = new_status((rg.shape[0],))
    if _nothing_to_flag(None, rg_r):
        return rg_r, status, tuple(shape)
    invalid = ~np.isfinite(rg).all(axis=1) | (rg < 0).any(axis=1)
    status[invalid] |= int(Status.INVALID_INPUT)
    status[~invalid & ~np.isfinite(rg_r).all(axis=1)] |= int(Status.OVERFLOW)
    rg_r = rg_r.copy()
    rg_r[status != 0] = _PLACEHOLDER_RANGES.astype(dt)
    return rg_r, status, tuple(shape)


def _placeholder_multi(n: int, dt: np.dtype[Any]) -> tuple[npt.NDArray[Any], npt.NDArray[Any]]:
    # Stations on a twisted ring (never coplanar for n >= 4) and a point inside: every
    # multi-station solver answers it cleanly.
    k = np.arange(n)
    angle = 2.0 * np.pi * k / n
    st = np.stack([np.cos(angle), np.sin(angle), (k % 2) - 0.5], axis=1)
    rg = np.linalg.norm(st - np.array([0.1, 0.2, 0.3]), axis=1)
    return st.astype(dt), rg.astype(dt)


def prepare_multi(stations: Any, ranges: Any, dtype: Any) -> Batch:
    """Check and round n-station input (n ≥ 3), as :func:`prepare` does for three.

    Parameters
    ----------
    stations : array-like, shape (..., n, 3)
        The station positions (any length unit).
    ranges : array-like, shape (..., n)
        The measured ranges (same unit); the batch shapes broadcast.
    dtype : float32 or float64
        The data dtype the inputs are rounded to.

    Returns
    -------
    Batch
        stations (N, n, 3), ranges (N, n) and (N,) flags INVALID_INPUT (NaN, inf,
        negative range) and OVERFLOW (beyond ``dtype``'s range); flagged rows hold a
        placeholder case. Malformed shapes or types raise ValueError or TypeError
        naming the argument.
    """
    dt = float_dtype(dtype, argument="dtype")
    st = _as_real_array(stations, "stations")
    rg = _as_real_array(ranges, "ranges")
    if st.ndim < 2 or st.shape[-1] != 3 or st.shape[-2] < 3:
        raise ValueError(f"stations must have shape (..., n, 3) with n >= 3, got {st.shape}")
    n = st.shape[-2]
    if rg.ndim < 1 or rg.shape[-1] != n:
        raise ValueError(f"ranges must have shape (..., {n}) to match stations, got {rg.shape}")
    batch_shape = _batch_shape(st, rg)
    st = np.broadcast_to(st, (*batch_shape, n, 3)).reshape(-1, n, 3)
    rg = np.broadcast_to(rg, (*batch_shape, n)).reshape(-1, n)
    with np.errstate(over="ignore", invalid="ignore"):
        st_r = st.astype(dt)
        rg_r = rg.astype(dt)
    # Rounded values all finite and no range negative as given: nothing to flag.
    if _nothing_to_flag(st_r, rg_r) and (rg.size == 0 or rg.min() >= 0):
        return Batch(st_r, rg_r, new_status((st_r.shape[0],)), tuple(batch_shape), dt)
    status = _input_flags(st, rg, st_r, rg_r)
    bad = status != 0
    if bad.any():
        ph_st, ph_rg = _placeholder_multi(n, dt)
        st_r[bad] = ph_st
        rg_r[bad] = ph_rg
    return Batch(st_r, rg_r, status, tuple(batch_shape), dt)


def prepare_sigma(sigma: Any, batch_shape: tuple[int, ...], n: int) -> npt.NDArray[Any]:
    """``sigma`` as given to :func:`roundoff.multilaterate`, checked, as (N, n) float64.

    Parameters
    ----------
    sigma : array-like
        A scalar, (..., 1) or (..., n) broadcastable to the batch shape + (n,).
    batch_shape : tuple of int
    n : int
        Stations per case.

    Returns
    -------
    ndarray, shape (N, n)
        ValueError naming ``sigma`` where it is negative, not finite or does not
        broadcast; TypeError where it is not numeric.
    """
    try:
        s = np.asarray(sigma, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"sigma must be numeric, got {type(sigma).__name__}") from exc
    try:
        s = np.broadcast_to(s, (*batch_shape, n))
    except ValueError as exc:
        raise ValueError(
            f"sigma of shape {s.shape} does not broadcast to the ranges' {(*batch_shape, n)}"
        ) from exc
    if not np.isfinite(s).all() or (s < 0).any():
        raise ValueError("sigma must be finite and non-negative")
    return s.reshape(-1, n)


def station_weights(
    sigma: npt.NDArray[np.float64], dtype: Any
) -> tuple[npt.NDArray[Any] | None, npt.NDArray[np.bool_]]:
    """The per-station weights of the least-squares objectives, wᵢ ∝ 1/σᵢ².

    Normalized per case as wᵢ = (σ_min/σᵢ)² (each quotient and square rounded once, then
    rounded to ``dtype``): in (0, 1], exactly 1 where a case's σ are all equal, so an
    equal-σ case is solved exactly as without weights. Solvers and the truth use these
    same numbers.

    Parameters
    ----------
    sigma : ndarray, shape (N, n)
        From :func:`prepare_sigma`.
    dtype : numpy dtype
        The data dtype.

    Returns
    -------
    weights : ndarray, shape (N, n), or None
        In ``dtype``; None where no case has unequal σ (nothing to weight).
    bad : ndarray of bool, shape (N,)
        Cases that mix σᵢ = 0 with σⱼ > 0 (a noiseless station's weight is infinite:
        INVALID_INPUT); their weights are 1.
    """
    s = np.asarray(sigma, dtype=np.float64)
    zero = s == 0
    bad = zero.any(axis=1) & ~zero.all(axis=1)
    equal = (s == s[:, :1]).all(axis=1)
    if equal.all() or not (~equal & ~bad).any():
        return None, bad
    lo = s.min(axis=1, keepdims=True)
    with np.errstate(all="ignore"):
        q = lo / s
        w = q * q
    w = np.where((equal | bad)[:, None], 1.0, w)
    # A weight below the dtype's smallest normal (σ ratios beyond 2^±60 or so in
    # float32) would lose its relative precision: such cases are refused too.
    tiny = ~(w >= np.finfo(dtype).tiny).all(axis=1)
    w = np.where(tiny[:, None], 1.0, w)
    return w.astype(dtype), bad | tiny
