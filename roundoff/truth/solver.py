"""The exact reference solution of a batch (docs/truth.md#what-is-exact).

The inputs are rounded to the working dtype and then taken as exact binary
rationals: every polynomial part of formula (12) is evaluated in Python
integers (:mod:`roundoff.truth.exact`), and only the square root of 4 D4 (truncated
at ``prec`` fractional bits) and the final division are inexact, far below
float64's resolution. Exact signs of D3 and D4 give the exact status.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import mpmath
import numpy as np
import numpy.typing as npt
from mpmath import libmp

from roundoff.core.dtypes import float_dtype
from roundoff.core.inputs import prepare
from roundoff.core.status import NO_ANSWER, Status
from roundoff.truth import exact
from roundoff.truth.float32 import round_pair_to_float32

#: Default precision in bits of the reference values (docs/truth.md#what-is-exact: ≥ 2·53 + 30).
DEFAULT_PREC = 192

_isqrt_shifted = np.frompyfunc(exact.sqrt_floor, 2, 1)
_to_float = np.frompyfunc(exact.rational_to_float, 3, 1)
_to_float_pair = np.frompyfunc(exact.rational_to_float_pair, 3, 2)
_sqrt_quotient = np.frompyfunc(exact.sqrt_quotient, 3, 2)


def _to_mpf(num: int, den: int, exp: int, prec: int) -> Any:
    if den == 0:
        return mpmath.mpf("nan")
    # make_mpf keeps all ``prec`` bits (mpf(...) would round to the context's precision).
    raw = libmp.mpf_shift(libmp.from_rational(num, den, prec, libmp.round_nearest), exp)
    return mpmath.mp.make_mpf(raw)


_to_mpf_u = np.frompyfunc(_to_mpf, 4, 1)


@dataclass(frozen=True)
class ExactSolution:
    """Exact branches of a batch, held as rationals num / den · 2^exp.

    num_upper, num_lower: (N, 3) object arrays of ints; den: (N,) (0 where the
    case has no answer); exp: (N,). ``status`` (batch shape) uses the same
    flags as the evaluations; ``sign_D3`` and ``sign_D4`` are the exact signs
    (int8, batch shape; 0 where there is no answer for D4).
    """

    num_upper: npt.NDArray[np.object_]
    num_lower: npt.NDArray[np.object_]
    den: npt.NDArray[np.object_]
    exp: npt.NDArray[np.object_]
    status: npt.NDArray[np.uint8]
    sign_D3: npt.NDArray[np.int8]
    sign_D4: npt.NDArray[np.int8]
    batch_shape: tuple[int, ...]
    dtype: np.dtype[np.floating[Any]]
    prec: int
    D3: npt.NDArray[np.float64]  # exact D3, D4 correctly rounded to float64 (batch shape)
    D4: npt.NDArray[np.float64]
    #: Exact named intermediates (docs/math.md) in float64, batch shape (vectors (..., 3)):
    #: D3, D4, B1, B2, D124 = D(p1,p2,p4), D134 = D(p1,p3,p4) correctly rounded; the
    #: geometric parts p± = foot ± height · normal: ``foot`` correctly rounded, ``height``
    #: = sqrt(D4/D3), ``sqrt_D4`` (= 6V) and the unit ``normal`` (v1 × v2)/|v1 × v2|
    #: within an ulp or two.
    #: NaN where there is no answer.
    intermediates: dict[str, npt.NDArray[np.float64]] = field(default_factory=dict)

    def take(self, rows: npt.NDArray[np.intp]) -> ExactSolution:
        """The same truth for the cases ``rows`` of a one-dimensional batch.

        Parameters
        ----------
        rows : ndarray of int, shape (K,)

        Returns
        -------
        ExactSolution
            Batch shape (K,).
        """
        if len(self.batch_shape) != 1:
            raise ValueError(f"take needs a one-dimensional batch, not {self.batch_shape}")
        names = ("num_upper", "num_lower", "den", "exp", "status", "sign_D3", "sign_D4", "D3", "D4")
        part = dataclasses.replace(
            self, **{name: getattr(self, name)[rows] for name in names},
            batch_shape=(int(rows.size),),
            intermediates={k: v[rows] for k, v in self.intermediates.items()},
        )  # fmt: skip
        # A case's float64 pairs depend on that case alone: a part keeps what the whole has
        # computed (converting the rationals again was half of a sweep's localization).
        if (pairs := self.__dict__.get("_pairs")) is not None:
            part.__dict__["_pairs"] = tuple((hi[rows], lo[rows]) for hi, lo in pairs)
        return part

    def _shape(self, a: npt.NDArray[Any]) -> npt.NDArray[Any]:
        return a.reshape(*self.batch_shape, 3)

    def _apply(self, func: Any, num: npt.NDArray[np.object_], *extra: Any) -> npt.NDArray[Any]:
        return func(num, self.den[:, None], self.exp[:, None], *extra)

    @cached_property
    def upper(self) -> npt.NDArray[np.object_]:
        """(..., 3) object array of mpmath numbers holding ``prec`` bits: the + branch.

        Arithmetic on them runs at mpmath's context precision: use
        ``mpmath.workprec`` to keep the bits.
        """
        return self._shape(self._apply(_to_mpf_u, self.num_upper, self.prec))

    @cached_property
    def lower(self) -> npt.NDArray[np.object_]:
        """(..., 3) object array of mpmath numbers at ``prec`` bits: the - branch."""
        return self._shape(self._apply(_to_mpf_u, self.num_lower, self.prec))

    def to_float64(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Both branches correctly rounded to float64.

        Returns
        -------
        tuple of ndarray
            (upper, lower), each (..., 3), NaN where there is no answer.
        """
        (uh, _), (lh, _) = self._pairs
        return uh, lh

    @cached_property
    def _pairs(self) -> tuple[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]], ...]:
        return self._compute_pairs()

    def to_float64_pair(
        self,
    ) -> tuple[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]], ...]:
        """Both branches as float64 double-doubles (about 106 bits).

        For measuring errors below one float64 ulp: err = (computed - hi) - lo; hi
        is the correctly rounded float64 value.

        Returns
        -------
        tuple
            ((hi, lo) of upper, (hi, lo) of lower), each array (..., 3).
        """
        return self._pairs

    def _compute_pairs(
        self,
    ) -> tuple[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]], ...]:
        """((hi, lo) of upper, (hi, lo) of lower): hi + lo carries ~106 bits.

        For measuring errors below one float64 ulp: err = (computed - hi) - lo.
        """
        pairs = []
        for num in (self.num_upper, self.num_lower):
            hi, lo = rational_pairs(num, self.den, self.exp)
            pairs.append((self._shape(hi), self._shape(lo)))
        return tuple(pairs)

    @cached_property
    def _rounded(self) -> tuple[npt.NDArray[np.floating[Any]], npt.NDArray[np.floating[Any]]]:
        (uh, ul), (lh, ll) = self._pairs
        if self.dtype == np.float64:
            return uh, lh
        return round_pair_to_float32(uh, ul), round_pair_to_float32(lh, ll)

    def rounded(self) -> tuple[npt.NDArray[np.floating[Any]], npt.NDArray[np.floating[Any]]]:
        """Both branches correctly rounded to the data dtype.

        Returns
        -------
        tuple of ndarray
            (upper, lower), each (..., 3) in the data dtype.
        """
        return self._rounded


def rational_pairs(
    num: npt.NDArray[np.object_], den: npt.NDArray[np.object_], exp: npt.NDArray[np.object_]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Rationals num / den · 2^exp as float64 double-doubles (about 106 bits).

    Parameters
    ----------
    num : ndarray of object, shape (N, 3)
        Integer numerators.
    den : ndarray of object, shape (N,)
        Positive denominators; 0 marks a row with no answer.
    exp : ndarray of object, shape (N,)
        Powers of two.

    Returns
    -------
    hi, lo : ndarray of float64, shape (N, 3)
        hi correctly rounded, lo the rounded remainder; NaN where den is 0.
    """
    ok = den != 0
    hi = np.full(num.shape, np.nan)
    lo = np.full(num.shape, np.nan)
    if ok.any():
        h, low = _to_float_pair(num[ok], den[ok, None], exp[ok, None])
        hi[ok] = h.astype(np.float64)
        lo[ok] = low.astype(np.float64)
    return hi, lo


def _boundary_measures(q: exact.Quantities, r: tuple[Any, ...]) -> dict[str, Any]:
    """Dimensionless distances to the two boundaries, correctly rounded to float64:
    ``D4_rel`` = D4 / (D3 L²) (signed squared relative height, L the largest
    range) and ``shape`` = sin of the station triangle's largest angle,
    sqrt(D3) / (ℓ_a ℓ_b) with ℓ_a, ℓ_b its two longest edges (0: collinear)."""
    n = len(q.D3)
    zero_exp = np.zeros(n, dtype=object)
    rmax = np.maximum(np.maximum(r[0], r[1]), r[2])
    den = 4 * q.D3 * rmax * rmax
    with np.errstate(invalid="ignore"):
        d4_rel = np.asarray(_to_float(q.F, np.where(den == 0, 1, den), zero_exp), np.float64)
    d4_rel = np.where(np.asarray(den == 0, dtype=bool), np.nan, d4_rel)
    sq = np.stack([q.s12, q.s13, q.s23], axis=1)
    sq.sort(axis=1)
    prod = sq[:, 1] * sq[:, 2]
    sin2 = np.asarray(_to_float(q.D3, np.where(prod == 0, 1, prod), zero_exp), np.float64)
    return {"D4_rel": d4_rel, "shape": np.sqrt(np.where(np.asarray(prod == 0, bool), 0.0, sin2))}


def _geometric_parts(
    q: exact.Quantities,
    num_upper: npt.NDArray[np.object_],
    num_lower: npt.NDArray[np.object_],
    den: npt.NDArray[np.object_],
    k: npt.NDArray[np.object_],
    ok: npt.NDArray[np.bool_],
) -> dict[str, npt.NDArray[np.float64]]:
    """foot (N, 3), height (N,), normal (N, 3) and sqrt_D4 (N,; 0 where D4 < 0) of the
    exact solution (NaN where not ok)."""
    n = ok.shape[0]
    foot = np.full((n, 3), np.nan)
    height = np.full(n, np.nan)
    normal = np.full((n, 3), np.nan)
    sqrt_D4 = np.full(n, np.nan)
    if ok.any():
        kk = k[ok]
        # The branches are (foot ± lift) / den: their sum is twice the foot, exactly.
        foot[ok] = _to_float(num_upper[ok] + num_lower[ok], 2 * den[ok, None], kk[:, None]).astype(
            np.float64
        )
        # height = sqrt(4 D4 / D3) / 2, in the integer units 2^k of the inputs.
        hq, he = _sqrt_quotient(q.F[ok], q.D3[ok], 64)
        height[ok] = _to_float(hq, np.full(hq.shape, 2, dtype=object), kk - he).astype(np.float64)
        # sqrt(D4) = sqrt(4 D4) / 2 = 6V, Kahan's tetrahedron volume, in units 2^(3k).
        vq, ve = _sqrt_quotient(q.F[ok], np.ones(hq.shape, dtype=object), 64)
        sqrt_D4[ok] = _to_float(vq, np.full(vq.shape, 2, dtype=object), 3 * kk - ve).astype(
            np.float64
        )
        rq, re = _sqrt_quotient(q.D3[ok], np.ones(hq.shape, dtype=object), 64)
        for i in range(3):
            normal[ok, i] = _to_float(q.n[i][ok], rq, re).astype(np.float64)
    return {"foot": foot, "height": height, "normal": normal, "sqrt_D4": sqrt_D4}


def _exact_statuses(
    q: exact.Quantities, prior: npt.NDArray[np.uint8]
) -> tuple[
    npt.NDArray[np.uint8], npt.NDArray[np.int8], npt.NDArray[np.int8], npt.NDArray[np.bool_]
]:
    """Flags, sign(D3), sign(D4) and "has an answer" from the exact quantities.

    Input flags stand; then exact D3 = 0 is DEGENERATE_STATIONS and exact D4 < 0
    NO_REAL_SOLUTION (sign(D4) is 0 where there is no answer).
    """
    n = prior.shape[0]
    status = prior.copy()
    D3_pos = np.asarray(q.D3 > 0, dtype=bool)
    F_sign = np.sign(q.F.astype(object)).astype(np.int8) if n else np.zeros(0, np.int8)
    given = prior != 0
    status[~given & ~D3_pos] |= int(Status.DEGENERATE_STATIONS)
    has_answer = ~given & D3_pos
    status[has_answer & (F_sign < 0)] |= int(Status.NO_REAL_SOLUTION)
    sign_D4 = np.where(has_answer, F_sign, 0).astype(np.int8)
    return status, D3_pos.astype(np.int8), sign_D4, has_answer


def _named_intermediates(
    q: exact.Quantities, r: tuple[Any, ...], kk: npt.NDArray[np.object_]
) -> dict[str, Any]:
    """The exact Cayley–Menger intermediates (and boundary measures) in float64, by name.

    ``kk`` (N,) are the exponents of the integer inputs: a quantity of degree d in
    lengths carries the factor 2^(d·k).
    """
    n = kk.shape[0]
    two, four = np.full(n, 2, dtype=object), np.full(n, 4, dtype=object)
    named: dict[str, Any] = {
        "D3": _to_float(q.D3, np.ones(n, dtype=object), 4 * kk).astype(np.float64),
        "D4": _to_float(q.F, four, 6 * kk).astype(np.float64),
        "B1": _to_float(q.b1, two, 4 * kk).astype(np.float64),
        "B2": _to_float(q.b2, two, 4 * kk).astype(np.float64),
        "D124": _to_float(q.D124x4, four, 4 * kk).astype(np.float64),
        "D134": _to_float(q.D134x4, four, 4 * kk).astype(np.float64),
    }
    named.update(_boundary_measures(q, r))
    return named


def _blanked(
    named: dict[str, Any], prior: npt.NDArray[np.bool_], shape: tuple[int, ...]
) -> dict[str, Any]:
    """The named intermediates in the batch shape, NaN where the input was rejected."""
    return {
        k: np.where(prior.reshape(-1, *[1] * (v.ndim - 1)), np.nan, v).reshape(
            (*shape, *v.shape[1:])
        )
        for k, v in named.items()
    }


def solve(
    stations: Any, ranges: Any, *, dtype: Any = "float64", prec: int = DEFAULT_PREC
) -> ExactSolution:
    """Exact solution of the inputs as rounded to ``dtype`` (docs/truth.md#what-is-exact).

    Parameters
    ----------
    stations : array-like, shape (..., 3, 3)
        Rows p1, p2, p3.
    ranges : array-like, shape (..., 3)
        r1, r2, r3.
    dtype : float32 or float64
        The data dtype the inputs are rounded to first.
    prec : int
        Bits of the reference values.

    Returns
    -------
    ExactSolution
        Both branches at ``prec`` bits and status flags: INVALID_INPUT, OVERFLOW
        (an input or the exact solution beyond the dtype's range),
        DEGENERATE_STATIONS (exact D3 = 0), NO_REAL_SOLUTION (exact D4 < 0, both
        branches at the foot point).
    """
    if prec < 2 * 53 + 30:
        raise ValueError(f"prec must be at least {2 * 53 + 30} bits, got {prec}")
    dt = float_dtype(dtype, argument="dtype")
    batch = prepare(stations, ranges, dt)
    n = batch.stations.shape[0]
    q, r, k = exact.exact_quantities(batch.stations, batch.ranges)

    status, sign_D3, sign_D4, has_answer = _exact_statuses(q, batch.status)
    prior = batch.status != 0
    root = _isqrt_shifted(q.F, prec)
    upper, lower, den = exact.solve_rational(q, root, prec)
    den = np.where(has_answer, den, 0)
    num_upper = np.stack(upper, axis=1)
    num_lower = np.stack(lower, axis=1)
    kk = k.astype(object)
    exact_named = _named_intermediates(q, r, kk)
    exact_named.update(_geometric_parts(q, num_upper, num_lower, den, kk, has_answer))
    D3f, D4f = exact_named["D3"], exact_named["D4"]
    sol = ExactSolution(
        num_upper, num_lower, den, kk, status, sign_D3, sign_D4, (n,), dt, prec, D3f, D4f
    )
    # An exact solution beyond the data dtype's range cannot be an evaluation's answer.
    pairs = sol.to_float64_pair()
    (up, _), (lo, _) = pairs
    with np.errstate(over="ignore", invalid="ignore"):
        big = ~np.isfinite(up.astype(dt)).all(axis=1) | ~np.isfinite(lo.astype(dt)).all(axis=1)
    status[has_answer & big] |= int(Status.OVERFLOW)
    no_answer = (status & int(NO_ANSWER)) != 0
    den = np.where(no_answer, 0, den)
    shape = batch.batch_shape
    final = ExactSolution(
        num_upper,
        num_lower,
        den,
        kk,
        status.reshape(shape),
        sign_D3.reshape(shape),
        np.where(no_answer, 0, sign_D4).astype(np.int8).reshape(shape),
        shape,
        dt,
        prec,
        np.where(prior, np.nan, D3f).reshape(shape),
        np.where(no_answer | prior, np.nan, D4f).reshape(shape),
        _blanked(exact_named, prior, shape),
    )
    # Hand the already converted branches over instead of converting twice.
    masked = tuple(
        tuple(np.where(no_answer[:, None], np.nan, a).reshape(*shape, 3) for a in pair)
        for pair in pairs
    )
    final.__dict__["_pairs"] = masked
    return final
