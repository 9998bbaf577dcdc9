"""What every filter shares: the couplings' names, the per-step flags, the inputs a
recursion was given and the result it returns, and the white-acceleration motion model
(the state x = (p, v) ∈ R⁶: F = [[I, dt I], [0, I]], Q = q [[dt³/3 I, dt²/2 I],
[dt²/2 I, dt I]])."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core.dtypes import float_dtype

FloatArray = npt.NDArray[np.float64]
Array = npt.NDArray[np.floating[Any]]

#: The couplings, in the order the report shows them.
COUPLINGS = ("loose", "loose_debiased", "ekf", "ukf")
#: Per-step flags of a track's result.
NO_FIX = 1  # the measurement of this epoch was not used (loose: the fix had a status)
NOT_PD = 2  # the covariance as the form holds it is not positive definite
FAILED = 4  # the filter stopped answering (NaN, s ≤ 0) at or before this step


@dataclass(frozen=True)
class TrackInputs:
    """What a filter's recursion was given, in its compute dtype (the exact recursion
    replays exactly these numbers): F, Q (6, 6); x0 (N, 6); P0 (N, 6, 6); for loose
    couplings z (N, T, 3) and R (N, T, 3, 3) with ``used`` (N, T); for the ekf the
    stations (N, n, 3), ranges (N, T, n) and r = σ_r² (a scalar array), and for the ukf
    its weights and spread as rounded (:func:`roundoff.tracking.unscented.weights`) and
    its time update: "linear" (F x, F P Fᵀ + Q: ours) or "unscented" (the transform of
    the posterior's sigma points through the motion: FilterPy's; the spread then holds
    n + λ)."""

    coupling: str
    F: Array
    Q: Array
    x0: Array
    P0: Array
    z: Array | None = None
    R: Array | None = None
    used: npt.NDArray[np.bool_] | None = None
    stations: Array | None = None
    ranges: Array | None = None
    r: Array | None = None
    ukf_weights: tuple[Array, Array, Any] | None = None
    ukf_predict: str = "linear"


@dataclass(frozen=True)
class TrackResult:
    """A filter's estimates over a batch of tracks: states (N, T + 1, 6) and covariances
    (N, T + 1, 6, 6) in float64 (read from the form's dtype; NaN once failed), flags
    (N, T + 1) of :data:`NO_FIX`, :data:`NOT_PD`, :data:`FAILED`, the innovations'
    normalized squares nis (N, T + 1) (sum over the epoch's scalar updates), and the
    inputs it ran on."""

    coupling: str
    form: str
    dtype: str
    compute_dtype: str
    states: FloatArray
    covariances: FloatArray
    flags: npt.NDArray[np.uint8]
    nis: FloatArray
    inputs: TrackInputs


def motion_model(dt: float, q: float, dtype: Any) -> tuple[Array, Array]:
    """F and Q of the white-acceleration model, each entry rounded once to ``dtype``.

    Parameters
    ----------
    dt : float
        Seconds per step.
    q : float
        Acceleration noise intensity (m²/s³).
    dtype : float32 or float64

    Returns
    -------
    F, Q : ndarray, shape (6, 6)
    """
    dt_ = float_dtype(dtype, argument="dtype")
    eye = np.eye(3)
    F = np.block([[eye, dt * eye], [0 * eye, eye]])
    cube, square = dt * dt * dt, dt * dt  # products, not **: no libm pow
    Q = q * np.block([[cube / 3 * eye, square / 2 * eye], [square / 2 * eye, dt * eye]])
    return F.astype(dt_), Q.astype(dt_)


def check_model(dt: float, q: float, sigma: float) -> None:
    """ValueError unless σ_r > 0 (finite), dt > 0 and q ≥ 0.

    Parameters
    ----------
    dt, q, sigma : float
    """
    if not (sigma > 0 and np.isfinite(sigma)) or not (dt > 0 and q >= 0):
        raise ValueError(f"need sigma > 0, dt > 0, q ≥ 0; got {sigma}, {dt}, {q}")


def shapes(stations: Any, ranges: Any, x0: Any, p0: Any) -> tuple[Any, ...]:
    """The inputs of :func:`track` as float64 arrays, their shapes checked (ValueError
    naming the argument); p0 (6,) is the diagonal of every track's P0.

    Parameters
    ----------
    stations, ranges, x0, p0 : array-like
        As for :func:`track`.

    Returns
    -------
    tuple of ndarray
        stations (N, n, 3), ranges (N, T, n), x0 (N, 6), P0 (N, 6, 6).
    """
    st = np.asarray(stations, dtype=np.float64)
    rg = np.asarray(ranges)
    x = np.asarray(x0, dtype=np.float64)
    if st.ndim != 3 or st.shape[2] != 3 or st.shape[1] < 3:
        raise ValueError(f"stations must have shape (N, n ≥ 3, 3), got {st.shape}")
    N, n, _ = st.shape
    if rg.ndim != 3 or rg.shape[0] != N or rg.shape[2] != n:
        raise ValueError(f"ranges must have shape (N, T, n) = ({N}, T, {n}), got {rg.shape}")
    if x.shape != (N, 6):
        raise ValueError(f"x0 must have shape ({N}, 6), got {x.shape}")
    P0 = np.asarray(p0, dtype=np.float64)
    if P0.shape == (6,):
        P0 = np.broadcast_to(np.diag(P0), (N, 6, 6))
    if P0.shape != (N, 6, 6):
        raise ValueError(f"p0 must have shape (6,) or ({N}, 6, 6), got {P0.shape}")
    return st, rg, x, P0
