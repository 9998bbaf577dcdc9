"""A filter judged both ways: against its own exact recursion (in units of u), and
statistically (NEES and NIS against their χ² bounds, RMSE over the posterior
Cramér–Rao bound).

Failure rule (docs/tracking.md#failure-rule): a track that stopped answering (flag FAILED) has an
infinite error at that step and every later one, and counts as inconsistent there;
a step where the exact recursion's two precisions disagree is not judged and is
counted (``truth_missing``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core import portable
from roundoff.tracking import linalg
from roundoff.tracking.model import FAILED, NOT_PD, TrackResult

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Numerical:
    """Errors against the exact recursion: e_u of the state and of the covariance per
    track and step (N, T + 1; inf once failed, NaN where the truth did not answer),
    steps whose covariance was not positive definite (N,), the first failed step (N,;
    T + 1 if none) and the steps the truth did not answer (N,)."""

    state_eu: FloatArray
    cov_eu: FloatArray
    not_pd_steps: npt.NDArray[np.int64]
    failed_at: npt.NDArray[np.int64]
    truth_missing: npt.NDArray[np.int64]


def numerical(result: TrackResult, truth: Any, tracks: Any = None) -> Numerical:
    """e_u = ‖x̂ − x*‖∞ / (u ‖x*‖∞) and the same for P, step by step.

    Parameters
    ----------
    result : TrackResult
    truth : tuple
        :func:`roundoff.truth.tracking.replay` of ``result.inputs`` for ``tracks``.
    tracks : sequence of int, optional
        The tracks the truth was replayed for (default all).

    Returns
    -------
    Numerical
    """
    (x_hi, x_lo, P_hi, P_lo), agree = truth
    idx = np.arange(result.states.shape[0]) if tracks is None else np.asarray(tracks)
    u = float(np.finfo(result.compute_dtype).eps) / 2
    flags = result.flags[idx]
    failed = (flags & FAILED) > 0
    with np.errstate(all="ignore"):
        ex = np.abs((result.states[idx] - x_hi) - x_lo).max(axis=2)
        sx = u * np.abs(x_hi).max(axis=2)
        eP = np.abs((result.covariances[idx] - P_hi) - P_lo).max(axis=(2, 3))
        sP = u * np.abs(P_hi).max(axis=(2, 3))
        state_eu = np.where(failed, np.inf, np.where(agree, ex / sx, np.nan))
        cov_eu = np.where(failed, np.inf, np.where(agree, eP / sP, np.nan))
    T1 = flags.shape[1]
    first = np.where(failed.any(axis=1), failed.argmax(axis=1), T1)
    return Numerical(
        state_eu,
        cov_eu,
        ((flags & NOT_PD) > 0).sum(axis=1),
        first.astype(np.int64),
        (~agree).sum(axis=1),
    )


def unreplayed(result: TrackResult) -> Numerical:
    """:class:`Numerical` of a filter with no exact recursion (a user's): e_u NaN
    (not judged) wherever it answered, inf once failed; no step counted as the truth's
    missing answer (there is no truth to miss).

    Parameters
    ----------
    result : TrackResult

    Returns
    -------
    Numerical
    """
    flags = result.flags
    failed = (flags & FAILED) > 0
    eu = np.where(failed, np.inf, np.nan)
    T1 = flags.shape[1]
    first = np.where(failed.any(axis=1), failed.argmax(axis=1), T1)
    zero = np.zeros(flags.shape[0], dtype=np.int64)
    not_pd = ((flags & NOT_PD) > 0).sum(axis=1)
    return Numerical(eu, eu.copy(), not_pd, first.astype(np.int64), zero)


#: Φ⁻¹(0.975): the standard normal quantile of the 95% two-sided band.
Z_975 = 1.959963984540054


def chi2_interval(dof: int) -> tuple[float, float]:
    """The two-sided 95% interval of a χ² variable with ``dof`` degrees of freedom, by
    the Wilson–Hilferty cube-root normal approximation (relative error below 1e-3 for
    dof ≥ 60, 2e-3 at 18; tests/test_tracking.py compares it with scipy's quantiles).

    Parameters
    ----------
    dof : int

    Returns
    -------
    (low, high) : tuple of float
    """
    c = 2.0 / (9.0 * dof)
    lo, hi = 1 - c - Z_975 * math.sqrt(c), 1 - c + Z_975 * math.sqrt(c)
    return dof * (lo * lo * lo), dof * (hi * hi * hi)


@dataclass(frozen=True)
class Statistical:
    """Against the true motion: the average NEES per step over the tracks still
    answering (T + 1,), its χ² band (low, high) for those tracks, the share of steps
    inside it, the average NIS per step, position RMSE per step (T + 1,) and the
    posterior Cramér–Rao bound on it (T + 1,)."""

    anees: FloatArray
    band: tuple[FloatArray, FloatArray]
    consistent_share: float
    anis: FloatArray
    rmse: FloatArray
    pcrb: FloatArray


def statistical(
    result: TrackResult, states: Any, stations: Any, sigma: float, model: Any = None
) -> Statistical:
    """NEES/NIS consistency and RMSE over the PCRB of a filter's run.

    Parameters
    ----------
    result : TrackResult
    states : array-like, shape (N, T + 1, 6)
        The true motion.
    stations : array-like, shape (N, n, 3)
        The anchors (rounded as the filter saw them).
    sigma : float
        The range noise σ_r (m).
    model : (F, Q), optional
        The dynamics the true motion follows (``TrackBatch.true_model()``), the PCRB's;
        default the filter's own (the same where the filter's model is the truth's: a
        coordinated turn is not constant velocity).

    Returns
    -------
    Statistical
    """
    x_true = np.asarray(states, dtype=np.float64)
    N, T1, m = x_true.shape
    alive = (result.flags & FAILED) == 0
    e = x_true - result.states
    with np.errstate(all="ignore"):
        y = portable.solve(
            np.where(alive[..., None, None], result.covariances, np.eye(m)).reshape(-1, m, m),
            np.where(alive[..., None], e, 0.0).reshape(-1, m),
        ).reshape(N, T1, m)
        nees = np.where(alive, portable.total(e * y, axis=-1), np.nan)
        count = alive.sum(axis=0)
        anees = portable.total(np.where(alive, nees, 0.0), axis=0) / count
        anis = portable.total(np.where(alive, result.nis, 0.0), axis=0) / count
        low = np.array([chi2_interval(int(c) * m)[0] / c if c else np.nan for c in count])
        high = np.array([chi2_interval(int(c) * m)[1] / c if c else np.nan for c in count])
        inside = (anees >= low) & (anees <= high)
        err2 = portable.total(e[..., :3] ** 2, axis=-1)
        rmse = np.sqrt(portable.total(np.where(alive, err2, np.inf), axis=0) / N)
    F_, Q_ = (result.inputs.F, result.inputs.Q) if model is None else model
    F = np.asarray(F_, dtype=np.float64)
    Q = np.asarray(Q_, dtype=np.float64)
    P0 = result.inputs.P0.astype(np.float64)[0]
    with np.errstate(over="ignore", invalid="ignore"):
        # Anchors so far that their squared distances overflow: no finite bound there.
        bound = pcrb(x_true, np.asarray(stations, dtype=np.float64), sigma, F, Q, P0)
    return Statistical(anees, (low, high), float(inside[1:].mean()), anis, rmse, bound)


def pcrb(
    states: FloatArray, stations: FloatArray, sigma: float, F: Any, Q: Any, P0: Any
) -> FloatArray:
    """The posterior Cramér–Rao bound on the position RMSE, step by step.

    Tichavský, Muravchik & Nehorai (IEEE TSP 46(5), 1998), for linear dynamics with
    additive Gaussian noise: J₀ = P₀⁻¹, J_{k+1} = (Q + F J_k⁻¹ Fᵀ)⁻¹ + E[Hᵀ R⁻¹ H],
    the expectation over the true states (here the tracks' average) of the range
    measurements' information Σᵢ uᵢuᵢᵀ/σ_r², uᵢ the unit vector from anchor i.

    Parameters
    ----------
    states : ndarray, shape (N, T + 1, 6)
    stations : ndarray, shape (N, n, 3)
    sigma : float
    F, Q, P0 : ndarray, shape (6, 6)

    Returns
    -------
    ndarray, shape (T + 1,)
        sqrt(trace of the position block of J_k⁻¹).
    """
    N, T1, _ = states.shape
    d = states[:, :, None, :3] - stations[:, None, :, :]
    u = d / portable.norm(d, axis=-1)[..., None]
    info = portable.total(u[..., :, None] * u[..., None, :], axis=2) / (sigma * sigma)
    mean_info = portable.total(info, axis=0) / N
    F_, Q_, cov = np.asarray(F), np.asarray(Q), np.array(P0, dtype=np.float64)  # J₀⁻¹ = P₀
    out = np.empty(T1)
    out[0] = math.sqrt(float(cov[0, 0] + cov[1, 1] + cov[2, 2]))
    for k in range(1, T1):
        C = linalg.mm(linalg.mm(F_[None], cov[None]), F_.T[None])[0] + Q_
        J = _inverse(C[None])[0]
        J[:3, :3] = J[:3, :3] + mean_info[k]
        cov = _inverse(J[None])[0]
        out[k] = math.sqrt(float(cov[0, 0] + cov[1, 1] + cov[2, 2]))
    return out


def _inverse(A: FloatArray) -> FloatArray:
    """Inverses of (N, m, m) by solving against the identity's columns."""
    N, m, _ = A.shape
    cols = [portable.solve(A, np.broadcast_to(np.eye(m)[j], (N, m))) for j in range(m)]
    return np.stack(cols, axis=2)
