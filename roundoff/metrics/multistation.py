"""Measuring multi-station solvers: round-off against the exact minimizer of their own
objective, and statistical efficiency against the Cramér–Rao bound.

The rules for the cases that go wrong (docs/multistation.md#the-rule-for-n-stations):

- The truth has no answer (collinear stations, the truth's own NOT_CONVERGED): the
  case is judged by status alone — right if the solver also gives no answer.
- The truth has an answer: the solver's answer counts if it is finite and raises no
  flag the truth does not (COPLANAR_STATIONS and, for ``best_triple``,
  NO_REAL_SOLUTION are the truth's too where they apply). Anything else — NaN, a
  status the exact problem does not have, NOT_CONVERGED — is a total loss: e_u = ∞,
  bits lost = the data precision's bits, in every table and in the recommendation.
- The coplanar boundary band: stations whose out-of-plane extent (smallest singular
  value of the centred stations over the largest, in float64 from the rounded data)
  is within 64·n·u of coplanar may be called coplanar or not; there a solver's
  mirror pair is judged by its branch nearer the truth, and a COPLANAR disagreement
  is not a loss.
- ``best_triple`` is measured against the exact trilateration of the triple it
  chose, by the branch nearer its answer (which branch it keeps is a statistical
  choice among the other stations, not a computation).
- Errors: with two exact minimizers (coplanar) the solver must give both: err is the
  smaller over the two pairings of the larger branch error; with one, err is the
  larger branch error. e_u = err / (u·S), S = max(‖x*‖∞, max |station coordinate|).
- Local minima (range least squares): a solver that ended far from the truth's
  global minimizer, at a point from which integer Newton certifies another local
  minimum, is measured against that one and counted as ``other_minimum``
  (:func:`roundoff.harness.multi.measure_block`): its arithmetic was right, its
  global choice is what the statistics measure.
- The side the data cannot tell (AMBIGUOUS_SIDE, the range truth's side test at the
  family's σ): the flag is judged on its own (``side_ok``: the solver's flag is the
  truth's), never as a loss; where solver and truth disagree on it, the answer is
  judged by its branch nearer an exact one, where both raise it, by the pairing.
- Statistics: the error against the true point uses the branch nearer to it (a user
  breaks a mirror ambiguity with prior knowledge); cases with no answer are left out
  of the RMSE and counted in the no-answer share; efficiency is measured on the
  cases whose side is identifiable, the ambiguous share beside it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core import portable
from roundoff.core.status import NO_ANSWER, Status

FloatArray = npt.NDArray[np.floating[Any]]
_COPLANAR = int(Status.COPLANAR_STATIONS)
_AMBIGUOUS = int(Status.AMBIGUOUS_SIDE)
_NOT_CONVERGED = int(Status.NOT_CONVERGED)
_NO_REAL = int(Status.NO_REAL_SOLUTION)
_NONE = int(NO_ANSWER) | _NOT_CONVERGED


def _norm(d: FloatArray) -> FloatArray:
    with np.errstate(invalid="ignore", over="ignore"):
        return portable.norm(d, axis=-1)


def coplanar_band(stations: FloatArray, bits: int) -> npt.NDArray[np.bool_]:
    """Stations within rounding of coplanar (the band where a COPLANAR call is free).

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
        As rounded to the data dtype.
    bits : int
        The data precision's significand bits (24 or 53).

    Returns
    -------
    ndarray of bool, shape (N,)
        σ₃ ≤ 64·n·2^-bits·σ₁ of the centred stations (exactly coplanar ones included).
    """
    st = np.asarray(stations, dtype=np.float64)
    a = st - st.mean(axis=1, keepdims=True)
    s, _ = portable.singular_values(a)
    return s[:, 2] <= 64 * st.shape[1] * 2.0**-bits * s[:, 0]


def judge_multi(
    upper: FloatArray,
    lower: FloatArray,
    status: npt.NDArray[Any],
    truth_pairs: tuple[tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]],
    truth_status: npt.NDArray[Any],
    stations: FloatArray,
    bits: int,
    nearest: bool = False,
) -> dict[str, npt.NDArray[Any]]:
    """e_u, bits lost and status agreement of a batch under the module's rules.

    Parameters
    ----------
    upper, lower : ndarray, shape (N, 3)
        The solver's branches (data dtype).
    status : ndarray, shape (N,)
        Its flags.
    truth_pairs : tuple
        ((hi, lo) of upper, (hi, lo) of lower) of the exact minimizer(s), float64
        double-doubles (:meth:`roundoff.truth.LeastSquaresTruth.to_float64_pair`).
    truth_status : ndarray, shape (N,)
        The exact flags.
    stations : ndarray, shape (N, n, 3)
        As rounded to the data dtype.
    bits : int
        The data precision's significand bits.
    nearest : bool
        Judge by the solver's branch nearer an exact branch (``best_triple``: its
        reference is a trilateration's mirror pair, of which it keeps one by a
        statistical choice, not by computing).

    Returns
    -------
    dict of str to ndarray, each (N,)
        ``e_u`` (∞ for a total loss, NaN where the truth has no answer), ``bits_lost``,
        ``answered`` (the solver's answer counts), ``status_ok`` (agreement where the
        truth has no answer; True elsewhere), ``band``.
    """
    (uh, ul), (lh, ll) = truth_pairs
    up = np.asarray(upper, dtype=np.float64)
    lo = np.asarray(lower, dtype=np.float64)
    st = np.asarray(status).astype(np.int64)
    ts = np.asarray(truth_status).astype(np.int64)
    band = coplanar_band(stations, bits)
    with np.errstate(invalid="ignore", over="ignore"):
        d_uu, d_ll = _norm((up - uh) - ul), _norm((lo - lh) - ll)
        d_ul, d_lu = _norm((up - lh) - ll), _norm((lo - uh) - ul)
        paired = np.minimum(np.maximum(d_uu, d_ll), np.maximum(d_ul, d_lu))
        nearer = np.minimum(np.minimum(d_uu, d_ul), np.minimum(d_lu, d_ll))
        solver_pair = (st & _COPLANAR) != 0
        # One of solver and truth finds the side ambiguous, the other not: the answer is
        # judged by its branch nearer an exact one (the flag is judged on its own).
        one_sided = ((st ^ ts) & _AMBIGUOUS) != 0
        coplanar_free = band & solver_pair & ((ts & _COPLANAR) == 0)
        err = np.where(coplanar_free | one_sided, nearer, paired)
        err = nearer if nearest else err
    truth_answers = (ts & _NONE) == 0
    free = np.where(band, _COPLANAR, 0) | (ts & (_COPLANAR | _NO_REAL)) | _AMBIGUOUS
    extra = st & ~free
    finite = np.isfinite(up).all(axis=1) & np.isfinite(lo).all(axis=1)
    answered = truth_answers & finite & (extra == 0)
    scale = np.fmax(
        np.abs(np.asarray(stations, dtype=np.float64)).max(axis=(1, 2)),
        np.fmax(np.abs(uh).max(axis=1), np.abs(lh).max(axis=1)),
    )
    u = 2.0**-bits
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        e_u = (err / np.fmax(scale, np.finfo(np.float64).tiny)) / u
    e_u = np.where(answered, e_u, np.inf)
    e_u = np.where(truth_answers, e_u, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        lost = np.minimum(portable.log2(np.fmax(e_u, 1.0)), float(bits))
    status_ok = np.where(truth_answers, True, (st & _NONE) != 0)
    return {
        "e_u": e_u,
        "bits_lost": lost,
        "answered": answered,
        "status_ok": status_ok,
        "band": band,
    }


def crb(stations: FloatArray, point: FloatArray, sigma: FloatArray) -> FloatArray:
    """The Cramér–Rao bound on the position error, √tr(J⁻¹), J = Σ uᵢuᵢᵀ / σᵢ².

    For independent Gaussian range noise of standard deviation σᵢ at station i (Patwari
    et al., "Locating the nodes", IEEE Signal Processing Magazine 22(4), 2005), uᵢ the
    unit vector from station i to the true point: the Fisher information of the ranges
    in the position is Σ uᵢuᵢᵀ / σᵢ² (per-anchor weights 1/σᵢ²).

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
    point : ndarray, shape (N, 3)
        The true points.
    sigma : ndarray, shape (N,) or (N, n)
        σ_r per case (0 gives 0), or per station (every σᵢ > 0; NaN for a case where
        one is 0 or not finite: a noiseless station makes J infinite along its uᵢ).

    Returns
    -------
    ndarray, shape (N,)
        In length units; ∞ where J is singular (the point on a line through all
        stations, or coplanar stations with the point on their plane).
    """
    d = np.asarray(point, dtype=np.float64)[:, None, :] - np.asarray(stations, dtype=np.float64)
    s = np.asarray(sigma, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        u = d / portable.norm(d, axis=2)[..., None]
        if s.ndim == 2:
            # Rows uᵢ/σᵢ: J is their Gram matrix, and the bound √tr(J⁻¹) itself.
            bad = ~(np.isfinite(s) & (s > 0)).all(axis=1)
            return np.where(bad, np.nan, _root_trace_inverse(u / s[..., None]))
        return s * _root_trace_inverse(u)


def _root_trace_inverse(rows: FloatArray) -> FloatArray:
    """√tr((Σ rᵢrᵢᵀ)⁻¹) over the rows rᵢ (N, n, 3), ∞ where the sum is singular."""
    # The eigenvalues of Σ rᵢrᵢᵀ are the squared singular values of the rows.
    sv, _ = portable.singular_values(rows)
    ev = sv * sv  # decreasing
    tr = np.where(ev[:, 2] > 1e-14 * ev[:, 0], portable.total(1.0 / ev, axis=1), np.inf)
    return np.asarray(np.sqrt(tr))


def error_to_true(upper: FloatArray, lower: FloatArray, point: FloatArray) -> FloatArray:
    """Distance from the solver's answer to the true point (the nearer branch).

    Parameters
    ----------
    upper, lower : ndarray, shape (N, 3)
    point : ndarray, shape (N, 3)

    Returns
    -------
    ndarray, shape (N,)
        NaN where there is no answer.
    """
    p = np.asarray(point, dtype=np.float64)
    return np.fmin(
        _norm(np.asarray(upper, np.float64) - p), _norm(np.asarray(lower, np.float64) - p)
    )
