"""The exact reference for more than three stations: least-squares minimizers.

``multilaterate`` answers, for the inputs as rounded to the data dtype and taken
as exact binary rationals, the minimizer of one of four objectives:

``"squared"``
    Σ(‖x − aᵢ‖² − rᵢ²)², squared-range least squares (Beck, Stoica & Li, IEEE TSP
    56(5), 2008): the **global** minimizer, exact up to the last step — the root μ
    of a degree-7 integer polynomial is bracketed by exact signs to 2^-230 of its
    scale (:mod:`roundoff.truth.squared`).
``"range"``
    Σ(‖x − aᵢ‖ − rᵢ)², range least squares (maximum likelihood under Gaussian
    range noise): a **locally** certified minimizer (:mod:`roundoff.truth.range_ls`);
    no closed form exists and no global certificate is given.
``"linear"``, ``"linear_centred"``
    The least-squares solution of the linearized system (one sphere subtracted,
    or the mean of them), exact rationals: the reference of the linear solvers.

Coplanar stations flag COPLANAR_STATIONS and give both mirror minimizers as
``upper``/``lower`` (upper on the side ν = (a₂ − a₁) × (aⱼ − a₁) points to);
collinear ones are DEGENERATE_STATIONS (a circle of minimizers). Given the range
noise σ, "range" runs the side test (:mod:`roundoff.truth.side`): AMBIGUOUS_SIDE and
both certified minima where the data cannot tell the two sides of the plane apart.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core.dtypes import float_dtype
from roundoff.core.inputs import prepare_multi, prepare_sigma, station_weights
from roundoff.core.status import MULTI_STATUS_DTYPE, NO_ANSWER, Status
from roundoff.truth import range_batch, range_ls, squared
from roundoff.truth.dyadic import integer_case, scaled_integers
from roundoff.truth.float32 import round_pair_to_float32
from roundoff.truth.solver import DEFAULT_PREC, _to_mpf_u, rational_pairs

#: The objectives the truth knows, and the solvers are measured against.
OBJECTIVES = ("squared", "range", "linear", "linear_centred")


@dataclass(frozen=True)
class LeastSquaresTruth:
    """Exact minimizers of a batch, held as rationals num / den · 2^exp.

    num_upper, num_lower: (N, 3) object arrays of ints; den (N,) (0: no answer);
    exp (N,); ``status`` (batch shape); equal branches unless COPLANAR_STATIONS.
    """

    num_upper: npt.NDArray[np.object_]
    num_lower: npt.NDArray[np.object_]
    den: npt.NDArray[np.object_]
    exp: npt.NDArray[np.object_]
    status: npt.NDArray[np.uint16]
    objective: str
    batch_shape: tuple[int, ...]
    dtype: np.dtype[np.floating[Any]]
    prec: int

    def _shape(self, a: npt.NDArray[Any]) -> npt.NDArray[Any]:
        return a.reshape(*self.batch_shape, 3)

    @cached_property
    def _pairs(self) -> tuple[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]], ...]:
        out = []
        for num in (self.num_upper, self.num_lower):
            hi, lo = rational_pairs(num, self.den, self.exp)
            out.append((self._shape(hi), self._shape(lo)))
        return tuple(out)

    def to_float64_pair(
        self,
    ) -> tuple[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]], ...]:
        """Both branches as float64 double-doubles (hi correctly rounded, lo the rest).

        Returns
        -------
        tuple
            ((hi, lo) of upper, (hi, lo) of lower), each (..., 3); NaN without answer.
        """
        return self._pairs

    def to_float64(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Both branches correctly rounded to float64.

        Returns
        -------
        tuple of ndarray
            (upper, lower), each (..., 3).
        """
        (uh, _), (lh, _) = self._pairs
        return uh, lh

    def rounded(self) -> tuple[npt.NDArray[np.floating[Any]], npt.NDArray[np.floating[Any]]]:
        """Both branches correctly rounded to the data dtype.

        Returns
        -------
        tuple of ndarray
            (upper, lower), each (..., 3) in the data dtype.
        """
        (uh, ul), (lh, ll) = self._pairs
        if self.dtype == np.float64:
            return uh, lh
        return round_pair_to_float32(uh, ul), round_pair_to_float32(lh, ll)

    @cached_property
    def upper(self) -> npt.NDArray[np.object_]:
        """(..., 3) object array of mpmath numbers holding ``prec`` bits."""
        return self._shape(
            _to_mpf_u(self.num_upper, self.den[:, None], self.exp[:, None], self.prec)
        )

    @cached_property
    def lower(self) -> npt.NDArray[np.object_]:
        """(..., 3) object array of mpmath numbers holding ``prec`` bits."""
        return self._shape(
            _to_mpf_u(self.num_lower, self.den[:, None], self.exp[:, None], self.prec)
        )


def multilaterate(
    stations: Any,
    ranges: Any,
    *,
    objective: str = "squared",
    dtype: Any = "float64",
    prec: int = DEFAULT_PREC,
    starts: Any = None,
    sigma: Any = None,
) -> LeastSquaresTruth:
    """The exact minimizer of a least-squares objective for n ≥ 3 stations.

    Parameters
    ----------
    stations : array-like, shape (..., n, 3)
        Station positions (any length unit).
    ranges : array-like, shape (..., n)
        Measured ranges, noisy or not (same unit).
    objective : str
        One of :data:`OBJECTIVES` (module docstring): "squared" is global and exact,
        "range" is certified locally only.
    dtype : float32 or float64
        Inputs are rounded to it first and then taken as exact.
    prec : int
        Bits kept of the irrational parts (square roots; the range Newton's steps).
    starts : array-like, shape (..., k, 3), optional
        More starting points for "range" (e.g. every solver's answers to these cases;
        NaN rows are skipped): each is refined and certified like the truth's own, and
        the certified minimum with the lowest objective wins.
    sigma : array-like, shape (..., n) or broadcastable, optional
        Range noise per station: the side test for "range" (module docstring), and,
        where a case's σᵢ differ, the weights wᵢ ∝ 1/σᵢ² of "squared" and "range"
        (:func:`roundoff.core.inputs.station_weights`, as exact integers: Σ wᵢρᵢ²);
        INVALID_INPUT for a case mixing σᵢ = 0 with σⱼ > 0. The linearized objectives
        take no weights (ValueError where they would differ).

    Returns
    -------
    LeastSquaresTruth
        Both branches and the exact statuses; ``to_float64_pair()`` for measuring.
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    dt = float_dtype(dtype, argument="dtype")
    batch = prepare_multi(stations, ranges, dt)
    N = batch.ranges.shape[0]
    status = batch.status.astype(MULTI_STATUS_DTYPE)
    n = batch.ranges.shape[1]
    sig = prepare_sigma(sigma, batch.batch_shape, n) if sigma is not None else None
    weights, bad = _weighting(sig, dt, objective, N)
    status[bad & (status == 0)] = int(Status.INVALID_INPUT)
    todo = np.flatnonzero(status == 0)
    cases = [integer_case(batch.stations[i], batch.ranges[i]) for i in todo]
    W = [None if weights is None else integer_weights(weights[i]) for i in todo]
    extra = None
    if starts is not None:
        extra = np.asarray(starts, dtype=np.float64).reshape(N, -1, 3)

    def solve(
        st: npt.NDArray[Any], rg: npt.NDArray[Any], cs: list[Any], rows: Any = todo
    ) -> list[Any]:
        ws = [W[int(np.searchsorted(todo, r))] for r in rows]
        if objective == "range":
            more = None if extra is None else extra[rows]
            sg = None if sig is None else sig[rows]
            return range_batch._range_answers(st, rg, cs, prec, more, sg, ws)
        if objective == "squared":
            pairs = zip(cs, ws, strict=True)
            return [(squared.squared_case(A, R, prec, w), k) for (A, R, k), w in pairs]
        centred = objective == "linear_centred"
        return [(squared.linear_case(A, R, centred), k) for A, R, k in cs]

    try:
        answers = solve(batch.stations[todo], batch.ranges[todo], cases)
    except ARITHMETIC:
        # One case's float starting guess out of range must not fail the batch: case by
        # case, and a case that still fails has no certified answer.
        answers = [
            _guarded(
                lambda st, rg, cs, i=i: solve(st, rg, cs, [i]),
                batch.stations[[i]],
                batch.ranges[[i]],
                c,
            )
            for i, c in zip(todo, cases, strict=True)
        ]
    num_up, num_lo, den, exp = _packed(todo, answers, status, N)
    return LeastSquaresTruth(
        num_up,
        num_lo,
        den,
        exp,
        status.reshape(batch.batch_shape),
        objective,
        batch.batch_shape,
        dt,
        prec,
    )


def _weighting(
    sig: npt.NDArray[Any] | None, dt: Any, objective: str, N: int
) -> tuple[npt.NDArray[Any] | None, npt.NDArray[np.bool_]]:
    """The batch's station weights and the cases refused for them (station_weights);
    ValueError where weights would apply to a linearized objective."""
    if sig is None:
        return None, np.zeros(N, dtype=bool)
    weights, bad = station_weights(sig, dt)
    if weights is not None and objective not in ("squared", "range"):
        raise ValueError(f"objective {objective!r} takes no per-station weights (sigma)")
    return weights, bad


def _packed(
    todo: npt.NDArray[np.intp], answers: list[Any], status: npt.NDArray[Any], N: int
) -> tuple[npt.NDArray[np.object_], ...]:
    """The answers of the cases solved as numerators, denominators and exponents (N, ...)
    (zeros where there is no answer); their statuses set in ``status``."""
    num_up = np.zeros((N, 3), dtype=object)
    num_lo = np.zeros((N, 3), dtype=object)
    den = np.zeros(N, dtype=object)
    exp = np.zeros(N, dtype=object)
    for i, ((flag, up, lo, d), k) in zip(todo, answers, strict=True):
        status[i] = flag
        if flag & int(NO_ANSWER) or d == 0:
            continue
        num_up[i], num_lo[i], den[i], exp[i] = up, lo, d, k
    return num_up, num_lo, den, exp


def integer_weights(w: npt.NDArray[Any]) -> list[int] | None:
    """One case's float weights as exact integers over a common power of two (the
    objective's scale does not move its minimizer); None where all are 1.

    Parameters
    ----------
    w : ndarray, shape (n,)
        Positive finite weights (:func:`roundoff.core.inputs.station_weights`).

    Returns
    -------
    list of int, or None
    """
    if (w == 1).all():
        return None
    ints, _ = scaled_integers(np.asarray(w, dtype=np.float64)[None])
    return [int(i) for i in ints[0]]


#: The errors of the floating-point parts of the truth (its starting guesses).
ARITHMETIC = (OverflowError, ZeroDivisionError, FloatingPointError)


def _guarded(solve: Any, st: npt.NDArray[Any], rg: npt.NDArray[Any], case: Any) -> Any:
    """One case's answer, or NOT_CONVERGED where its floating-point part overflows."""
    try:
        return solve(st, rg, [case])[0]
    except ARITHMETIC:
        return (int(Status.NOT_CONVERGED), [0, 0, 0], [0, 0, 0], 0), case[2]


def nearest_local_minimum(
    stations: Any,
    ranges: Any,
    points: Any,
    *,
    dtype: Any = "float64",
    prec: int = DEFAULT_PREC,
    sigma: Any = None,
) -> tuple[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]], npt.NDArray[np.bool_]]:
    """The certified local minimizer of range least squares that Newton reaches from
    given points (the one a local solver that ended there was converging to).

    Parameters
    ----------
    stations : array-like, shape (N, n, 3)
    ranges : array-like, shape (N, n)
    points : array-like, shape (N, 3)
        Where a solver stopped (float64).
    dtype : float32 or float64
        The data dtype the inputs are rounded to.
    prec : int
        Bits of the certificate.
    sigma : array-like, shape (N, n) or broadcastable, optional
        Per-station noise: the objective's weights where they differ, as for
        :func:`multilaterate`.

    Returns
    -------
    (hi, lo) : tuple of ndarray, shape (N, 3)
        The minimizer as a float64 double-double (NaN where none was certified).
    found : ndarray of bool, shape (N,)
    """
    dt = float_dtype(dtype, argument="dtype")
    batch = prepare_multi(stations, ranges, dt)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    N = pts.shape[0]
    frac = prec + 32
    num = np.zeros((N, 3), dtype=object)
    den = np.zeros(N, dtype=object)
    exp = np.zeros(N, dtype=object)
    found = np.zeros(N, dtype=bool)
    n = batch.ranges.shape[1]
    sig = prepare_sigma(sigma, batch.batch_shape, n) if sigma is not None else None
    weights, bad = station_weights(sig, dt) if sig is not None else (None, np.zeros(N, bool))
    for i in range(N):
        if batch.status[i] != 0 or bad[i] or not np.isfinite(pts[i]).all():
            continue
        A, R, k = integer_case(batch.stations[i], batch.ranges[i])
        W = None if weights is None else integer_weights(weights[i])
        got = range_ls.refine(
            [range_ls.to_fixed(float(c), k, frac) for c in pts[i]], A, R, frac, prec, W
        )
        if got is not None:
            num[i], den[i], exp[i], found[i] = got[0], 1 << frac, k, True
    return rational_pairs(num, den, exp), found
