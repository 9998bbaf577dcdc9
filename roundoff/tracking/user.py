"""A user's own filter beside ours: a registry like the methods', and its run as a
:class:`~roundoff.tracking.model.TrackResult`.

A filter is a function

    run(stations, ranges, x0, p0, *, dt, q, sigma) -> (states, covariances)

given stations (N, n, 3), ranges (N, T, n) and x0 (N, 6) rounded to the data dtype (and
in it), p0 (N, 6, 6) in that dtype, the step dt (s), the acceleration noise intensity q
(m²/s³) and the range noise σ_r (m) of the white-acceleration model
(:func:`roundoff.tracking.model.motion_model`); it returns its estimates at steps
0 … T, states (N, T + 1, 6) and covariances (N, T + 1, 6, 6), in the float dtype it
computed in (float32 or float64). Its recursion is not known to the harness, so it has
no exact replay and no e_u: it is judged statistically (NEES in band, RMSE over the
posterior Cramér–Rao bound), and by the tracks it lost (a non-finite estimate: that step
and every later one count as failed) and the steps whose covariance is not positive
definite (a Cholesky factorization in the filter's own dtype does not run to the end).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.tracking.linalg import positive_definite
from roundoff.tracking.model import (
    COUPLINGS,
    FAILED,
    NOT_PD,
    TrackInputs,
    TrackResult,
    check_model,
    motion_model,
    shapes,
)

#: The signature of a user's filter (module docstring).
Run = Callable[..., tuple[Any, Any]]


@dataclass(frozen=True)
class UserFilter:
    """A registered filter: its name (what the tables show as its coupling), the
    function, and a one-line summary."""

    name: str
    run: Run
    summary: str


_FILTERS: dict[str, UserFilter] = {}


def register_filter(name: str, run: Run, summary: str = "") -> UserFilter:
    """Add a filter under ``name`` (:func:`roundoff.track` then takes it as a coupling).

    Parameters
    ----------
    name : str
        Not one of the built-in couplings.
    run : callable
        The filter (module docstring).
    summary : str

    Returns
    -------
    UserFilter
    """
    if not isinstance(name, str) or not name:
        raise TypeError(f"name must be a non-empty str, got {name!r}")
    if name in COUPLINGS:
        raise ValueError(f"name {name!r} is a built-in coupling: {COUPLINGS}")
    if not callable(run):
        raise TypeError(f"filter {name!r}: run must be callable, got {type(run).__name__}")
    f = UserFilter(name, run, summary or f"user-supplied {name}")
    _FILTERS[name] = f
    return f


def filter_names() -> list[str]:
    """The registered user filters' names, in registration order.

    Returns
    -------
    list of str
    """
    return list(_FILTERS)


def get_filter(name: str) -> UserFilter | None:
    """A registered filter by name; ``package.module:function`` is imported and
    registered under that name (what a worker process is given); None for any other
    unknown name.

    Parameters
    ----------
    name : str

    Returns
    -------
    UserFilter or None
    """
    if name in _FILTERS:
        return _FILTERS[name]
    if ":" not in name:
        return None
    import importlib
    import os
    import sys

    module_name, _, attr = name.partition(":")
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    try:
        run = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError, ValueError) as exc:
        raise ValueError(f"filter {name!r}: cannot import it ({exc})") from exc
    return register_filter(name, run)


def track_user(
    name: str,
    stations: Any,
    ranges: Any,
    x0: Any,
    p0: Any,
    *,
    dt: float,
    q: float,
    sigma: float,
    form: str | None = None,
    engine: str = "numpy",
    dtype: Any = "float64",
    compute_dtype: Any | None = None,
) -> TrackResult:
    """:func:`roundoff.track` with a user's filter as the coupling (its arguments).

    Parameters
    ----------
    name : str
        A registered filter, or ``package.module:function``.
    stations, ranges, x0, p0, dt, q, sigma, dtype
        As for :func:`roundoff.track`.
    form : str, optional
        None or "own" (the filter has its own).
    engine : str
        "numpy" (the filter is the user's code).
    compute_dtype : None
        The filter computes in a dtype of its own choosing (its outputs say which).

    Returns
    -------
    TrackResult
    """
    from roundoff.core.dtypes import float_dtype

    f = get_filter(name) if isinstance(name, str) else None
    if f is None:
        raise ValueError(
            f"coupling must be one of {COUPLINGS}, a registered filter {filter_names()} or "
            f"package.module:function, got {name!r}"
        )
    if form not in (None, "own"):
        raise ValueError(f"form: a user's filter {name!r} has its own form, got {form!r}")
    if engine != "numpy" or compute_dtype is not None:
        raise ValueError(
            f"engine and compute_dtype: a user's filter {name!r} runs as written, in the "
            "dtype it chooses"
        )
    check_model(dt, q, sigma)
    dt_ = float_dtype(dtype, argument="dtype")
    st, rg, x, P0 = shapes(stations, ranges, x0, p0)
    F, Q = motion_model(dt, q, dt_)
    inputs = TrackInputs(
        f.name, F, Q, x.astype(dt_), P0.astype(dt_), stations=st.astype(dt_),
        ranges=rg.astype(dt_), r=np.asarray(sigma * sigma, dtype=dt_),
    )  # fmt: skip
    return run_user(f, inputs, dt, q, sigma, dt_)


def run_user(
    f: UserFilter, inputs: TrackInputs, dt: float, q: float, sigma: float, dtype: Any
) -> TrackResult:
    """Run a user's filter on the rounded inputs and flag its steps.

    Parameters
    ----------
    f : UserFilter
    inputs : TrackInputs
        Stations, ranges, x0 and P0 in the data dtype (F, Q as the harness's model).
    dt, q, sigma : float
    dtype : numpy dtype
        The data dtype.

    Returns
    -------
    TrackResult
        ``form`` "own"; ``nis`` NaN (not known); flags FAILED from the first non-finite
        estimate on, NOT_PD where the covariance is not positive definite.
    """
    assert inputs.stations is not None and inputs.ranges is not None
    tracks = range(inputs.ranges.shape[0])
    try:
        states, covs = _called(f, inputs, tracks, dt, q, sigma)
    except _Raised as raised:
        exc = raised.__cause__
        # One track must not take the batch with it (a LinAlgError on a singular
        # innovation covariance, say): one track at a time, a raising one failed from
        # step 0.
        warnings.warn(
            f"filter {f.name!r} raised {type(exc).__name__} ({exc}) on the batch: its "
            "tracks run one at a time, and a track that raises is failed from step 0",
            RuntimeWarning,
            stacklevel=2,
        )
        parts = [_one_track(f, inputs, j, dt, q, sigma, dtype) for j in tracks]
        kind = np.result_type(*(p[0].dtype for p in parts))
        states = np.concatenate([p[0].astype(kind) for p in parts])
        covs = np.concatenate([p[1].astype(kind) for p in parts])
    flags = _flags(states, covs)
    failed = (flags & FAILED) > 0
    return TrackResult(
        f.name,
        "own",
        np.dtype(dtype).name,
        states.dtype.name,
        np.where(failed[..., None], np.nan, states.astype(np.float64)),
        np.where(failed[..., None, None], np.nan, covs.astype(np.float64)),
        flags,
        np.full(states.shape[:2], np.nan),
        inputs,
    )


class _Raised(Exception):
    """The user's filter raised (the exception is the cause): not a malformed output."""


def _called(
    f: UserFilter, inputs: TrackInputs, tracks: Any, dt: float, q: float, sigma: float
) -> tuple[Any, Any]:
    """The filter on the ``tracks`` (a range or index list) of the inputs, its output's
    type, shapes and dtypes checked (TypeError/ValueError naming the filter)."""
    assert inputs.stations is not None and inputs.ranges is not None
    idx = np.arange(inputs.ranges.shape[0])[tracks]
    N, T = idx.size, inputs.ranges.shape[1]
    try:
        out = f.run(
            inputs.stations[idx], inputs.ranges[idx], inputs.x0[idx], inputs.P0[idx],
            dt=dt, q=q, sigma=sigma,
        )  # fmt: skip
    except Exception as exc:  # the user's code: whatever it raises (LinAlgError, say)
        raise _Raised from exc
    if not (isinstance(out, tuple) and len(out) == 2):
        raise TypeError(f"filter {f.name!r} must return (states, covariances)")
    states, covs = (np.asarray(a) for a in out)
    wanted = (("states", states, (N, T + 1, 6)), ("covariances", covs, (N, T + 1, 6, 6)))
    for what, a, shape in wanted:
        if a.shape != shape:
            raise ValueError(f"filter {f.name!r}: {what} must have shape {shape}, got {a.shape}")
        if a.dtype not in (np.float32, np.float64):
            raise TypeError(f"filter {f.name!r}: {what} must be float32 or float64, got {a.dtype}")
    return states, covs


def _one_track(
    f: UserFilter, inputs: TrackInputs, j: int, dt: float, q: float, sigma: float, dtype: Any
) -> tuple[Any, Any]:
    """Track ``j`` alone; NaN throughout (failed from step 0) where the filter raises."""
    try:
        return _called(f, inputs, [j], dt, q, sigma)
    except _Raised:
        assert inputs.ranges is not None
        T1 = inputs.ranges.shape[1] + 1
        return np.full((1, T1, 6), np.nan, dtype=dtype), np.full((1, T1, 6, 6), np.nan, dtype=dtype)


def _flags(states: Any, covs: Any) -> npt.NDArray[np.uint8]:
    """FAILED from the first step with a non-finite estimate on (a filter that stopped
    answering loses everything after), NOT_PD where the covariance as returned is not
    positive definite (tested in its own dtype)."""
    N, T1 = states.shape[:2]
    bad = ~(np.isfinite(states).all(axis=2) & np.isfinite(covs).all(axis=(2, 3)))
    failed = np.logical_or.accumulate(bad, axis=1)
    with np.errstate(all="ignore"):
        pd = positive_definite(covs.reshape(N * T1, 6, 6)).reshape(N, T1)
    flags = np.where(failed, FAILED, 0) | np.where(~pd & ~failed, NOT_PD, 0)
    return flags.astype(np.uint8)
