"""``certified``: every answer the exact solution correctly rounded, with its exact status.

Ziv's strategy for trilateration (docs/certified.md): the frame algorithm of ``stable``
and ``compensated`` (:mod:`roundoff.methods._frame`) runs in double-word arithmetic that
also carries a rigorous bound on each quantity's distance to its exact value
(:class:`_CertifiedArithmetic`; the scalar form is :mod:`.compiled._certified`). Where
the bounds prove the sign of every quantity that decides the status (the frame's edge
length, the normal's length and the squared height) and prove that each of the six
output coordinates rounds to one working-precision number, that number is the answer.
Every other case — a bound that cannot decide, an input the frame does not take (NaN,
inf, a negative range, a scaling that would round) — goes on: a float32 case to the
float64 fast path (:func:`through_float64`), and what is still left to the exact
evaluation (:func:`roundoff.truth.solve_rounded`), rounded once (:func:`staged`,
:func:`answered`). Either way the answer is the
exact solution of the inputs as given, correctly rounded to nearest (ties to even), and
the status is the exact one: no band.

The rounding is to the compute dtype: with float32 data computed in float64 the float64
answer is correctly rounded and then rounded again to float32 (docs/certified.md#mixed).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.kernels import eft
from roundoff.methods import _frame
from roundoff.methods.registry import register

#: Constants of the bound, in units of u² (docs/certified.md#the-bound); the kernel's are
#: the same (tests/test_certified.py).
ADD_U2 = 3.0
MUL_U2 = 8.0
ROUNDING_U = 16.0

CW = tuple[FloatArray, FloatArray, FloatArray]
#: A fast path: ``marked(stations, ranges) -> (MethodOutput, undecided)``.
Marked = Callable[[FloatArray, FloatArray], tuple[MethodOutput, npt.NDArray[np.bool_]]]


class _CertifiedArithmetic:
    """Triples (hi, lo, err) of working-precision arrays: a double word and a bound on
    its distance to the exact value (the numpy form of :mod:`.compiled._certified`,
    operation for operation)."""

    def __init__(self, dtype: np.dtype[Any]) -> None:
        t = dtype.type
        info = np.finfo(dtype)
        self.t = t
        self.u = t(info.eps / 2)
        self.eta = t(info.smallest_subnormal)
        self.tiny = t(info.tiny)
        self.max = t(info.max)
        self.p = int(info.nmant) + 1
        lift = t(2.0 ** (self.p + 1))
        self.guard = (self.tiny * lift) * lift
        self.zero = t(0.0)

    # -- the bound's own rounding ---------------------------------------------------------
    def up(self, s: FloatArray) -> FloatArray:
        t = self.t
        grown = s * (t(1.0) + t(ROUNDING_U) * self.u)
        return grown + np.where(s > self.zero, self.eta, self.zero)

    def pp(self, a: FloatArray, b: FloatArray) -> FloatArray:
        return a * b + np.where((a > self.zero) & (b > self.zero), self.eta, self.zero)

    # -- the operations ---------------------------------------------------------------------
    def lift(self, x: FloatArray) -> CW:
        z = np.zeros_like(x)
        return x, z, z.copy()

    def diff(self, x: FloatArray, y: FloatArray) -> CW:
        h, lo = eft.two_sum(x, -y)
        return h, lo, np.zeros_like(h)

    def add(self, x: CW, y: CW) -> CW:
        h, lo = eft.add((x[0], x[1]), (y[0], y[1]))
        t, u = self.t, self.u
        own = (t(ADD_U2) * u * u) * np.abs(h)
        return h, lo, self.up(x[2] + y[2] + own)

    def neg(self, x: CW) -> CW:
        return -x[0], -x[1], x[2]

    def sub(self, x: CW, y: CW) -> CW:
        return self.add(x, self.neg(y))

    def mul(self, x: CW, y: CW) -> CW:
        h, lo = eft.mul((x[0], x[1]), (y[0], y[1]))
        t, u = self.t, self.u
        one_u = t(1.0) + u
        ax, ay = np.abs(x[0]), np.abs(y[0])
        P = ax * ay
        small = (P > self.zero) & (P < self.guard)
        own = np.where(small, t(4.0) * P + t(16.0) * self.eta, (t(MUL_U2) * u * u) * P)
        err = (ax * y[2]) * one_u + (ay * x[2]) * one_u + x[2] * y[2] + own
        lossy = (P > self.zero) | (x[2] > self.zero) | (y[2] > self.zero)
        return h, lo, self.up(err) + np.where(lossy, t(4.0) * self.eta, self.zero)

    def div(self, x: CW, y: CW) -> CW:
        with np.errstate(divide="ignore", invalid="ignore"):
            q1 = x[0] / y[0]
            r1 = eft.sub((x[0], x[1]), eft.mul(eft.dw(q1), (y[0], y[1])))
            qh, ql = eft.fast_two_sum(q1, r1[0] / y[0])
        t, u, zero = self.t, self.u, np.zeros_like(qh)
        r = self.add((x[0], x[1], zero), self.neg(self.mul((qh, ql, zero), (y[0], y[1], zero))))
        one_u = t(1.0) + u
        num = np.abs(r[0]) * one_u + r[2] + x[2] + self.pp(np.abs(qh) * one_u, y[2])
        four_u = t(4.0) * u
        den = (np.abs(y[0]) * (t(1.0) - four_u) - y[2] * (t(1.0) + four_u)) * (t(1.0) - four_u)
        with np.errstate(divide="ignore", invalid="ignore"):
            err = np.where(den > self.zero, self.up(num / den), t(np.inf))
        return qh, ql, err

    def sqrt(self, x: CW) -> CW:
        sh, sl = eft.sqrt((x[0], x[1]))
        t, u, zero = self.t, self.u, np.zeros_like(sh)
        four_u = t(4.0) * u
        positive = (x[0] > self.zero) & (x[0] * (t(1.0) - four_u) > x[2])
        exact_zero = (x[0] == self.zero) & (x[1] == self.zero) & (x[2] == self.zero)
        r = self.add((x[0], x[1], zero), self.neg(self.mul((sh, sl, zero), (sh, sl, zero))))
        num = np.abs(r[0]) * (t(1.0) + u) + r[2] + x[2]
        den = sh * (t(1.0) - four_u)
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = np.where(positive & (den > self.zero), self.up(num / den), t(np.inf))
        return sh, sl, np.where(exact_zero, self.zero, bound)

    def _exact_scaling_loss(self, h: FloatArray, lo: FloatArray, e: FloatArray) -> FloatArray:
        low = self.t(4.0) * self.tiny
        inexact = (
            (e > self.zero)
            | ((h != self.zero) & (np.abs(h) < low))
            | ((lo != self.zero) & (np.abs(lo) < low))
        )
        return np.where(inexact, self.eta, self.zero)

    def half(self, a: CW) -> CW:
        c = self.t(0.5)
        return a[0] * c, a[1] * c, a[2] * c + self._exact_scaling_loss(*a)

    def twice(self, a: CW) -> CW:
        c = self.t(2.0)
        return a[0] * c, a[1] * c, a[2] * c

    def scale(self, a: CW, f: _frame.Pow2) -> CW:
        t, u, eta = self.t, self.u, self.eta
        hi = (a[0] * f[0]) * f[1]
        lo = (a[1] * f[0]) * f[1]
        sub = np.abs(hi) < self.tiny
        # compensated's scaling: a pair scaled into the subnormal range is rounded once.
        h = np.where(sub, ((a[0] + a[1]) * f[0]) * f[1], hi)
        lo = np.where(sub, self.zero, lo)
        err = (a[2] * f[0]) * f[1] + np.where(a[2] > self.zero, eta, self.zero)
        rounded_pair = (((u * np.abs(a[0])) * f[0]) * f[1]) * (t(1.0) + u) + eta + eta
        err = err + np.where(sub, rounded_pair, self.zero)
        err = err + np.where(lo != self.zero, eta, self.zero)
        return h, lo, self.up(err)

    def lead(self, a: CW) -> FloatArray:
        t, u = self.t, self.u
        proven = np.abs(a[0]) * (t(1.0) - t(4.0) * u) > a[2]
        exact_zero = (a[0] == self.zero) & (a[1] == self.zero) & (a[2] == self.zero)
        return np.where(proven | exact_zero, a[0], t(np.nan))

    def where(self, cond: npt.NDArray[np.bool_], a: CW, b: CW) -> CW:
        return np.where(cond, a[0], b[0]), np.where(cond, a[1], b[1]), np.where(cond, a[2], b[2])

    def gaps(self, r: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The distances from r to its two working-precision neighbours (below, above)."""
        t = self.t
        ar = np.abs(r)
        normal = ar >= self.tiny
        _, e = np.frexp(np.where(normal & np.isfinite(ar), ar, self.tiny))
        one = np.ones_like(r)
        ulp = np.where(normal, np.ldexp(one, e - self.p), self.eta)
        power = normal & (ar > self.tiny) & (ar == np.ldexp(one, e - 1))
        toward = np.where(power, ulp * t(0.5), ulp)
        positive = r > self.zero
        return np.where(positive, toward, ulp), np.where(positive, ulp, toward)

    def rounded(self, a: CW) -> FloatArray:
        h, lo, e = a
        t, u = self.t, self.u
        with np.errstate(invalid="ignore", over="ignore"):
            below, above = self.gaps(h)
            eb = e * (t(1.0) + t(4.0) * u)
            half_ = t(0.5)
            normal = np.abs(h) >= self.tiny
            inside = (below * half_ + lo > eb) & (above * half_ - lo > eb)
        exact_small = (lo == self.zero) & (e == self.zero)
        finite = np.isfinite(h) & np.isfinite(e) & (np.abs(h) < self.max)
        ok = finite & np.where(normal, inside, exact_small)
        return np.where(ok, h + self.zero, t(np.nan))

    def undecided(
        self, lead_d: FloatArray, lead_nn: FloatArray, lead_z2: FloatArray
    ) -> npt.NDArray[np.bool_]:
        return ~(np.isfinite(lead_d) & np.isfinite(lead_nn) & np.isfinite(lead_z2))


def screened(stations: FloatArray, ranges: FloatArray) -> npt.NDArray[np.bool_]:
    """Cases the frame's bound does not cover: a non-finite input, a negative range, or
    a step-1 scaling below 1 that would round an input (a nonzero one below 4 · tiny
    after it).

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    t = stations.dtype.type
    values = np.concatenate([stations.reshape(-1, 9), ranges], axis=1)
    with np.errstate(invalid="ignore"):
        finite = np.isfinite(values).all(axis=1)
        negative = (ranges < 0).any(axis=1)
        mags = np.abs(values)
        big = mags.max(axis=1)
        k1 = _frame.exponent_below_one(big)
        f1 = _frame.pow2(k1, stations.dtype)
        smallest = np.where(mags > 0, mags, t(np.inf)).min(axis=1)
        scaled = (smallest * f1[0]) * f1[1]
    rounds = scaled < t(4.0) * t(np.finfo(stations.dtype).tiny)
    return ~finite | negative | rounds


def through_float64(
    stations: FloatArray,
    ranges: FloatArray,
    out: MethodOutput,
    rows: npt.NDArray[np.intp],
    marked: Marked,
) -> npt.NDArray[np.intp]:
    """Float32 cases the float32 fast path left, tried by the float64 one (Ziv's second
    stage, docs/certified.md#the-float64-stage).

    Where the float64 fast path proves its answer it is the exact solution of the same
    (exactly converted) data rounded to float64, with the exact status; rounding that to
    float32 is the float32 correct rounding unless it lies on a float32 midpoint (or
    beyond float32's range), and those cases stay left.

    Parameters
    ----------
    stations : ndarray of float32, shape (N, 3, 3)
    ranges : ndarray of float32, shape (N, 3)
    out : MethodOutput
        Modified in place for the cases decided.
    rows : ndarray of int
        The cases left by the float32 fast path.
    marked : callable
        The fast path, ``marked(stations, ranges) -> (MethodOutput, undecided)``.

    Returns
    -------
    ndarray of int
        The cases still left (for the exact evaluation).
    """
    if not rows.size:
        return rows
    from roundoff.truth.float32 import on_float32_midpoint

    wide, left = marked(stations[rows].astype(np.float64), ranges[rows].astype(np.float64))
    branches = np.concatenate([wide.upper, wide.lower], axis=1)
    # A proven case has finite branches (OK or NO_REAL_SOLUTION): none is NaN here.
    with np.errstate(invalid="ignore"):
        beyond = ~(np.abs(branches) <= float(np.finfo(np.float32).max))
    bad = left | on_float32_midpoint(branches).any(axis=1) | beyond.any(axis=1)
    done = ~bad
    if done.any():
        take = rows[done]
        out.upper[take] = wide.upper[done].astype(np.float32)
        out.lower[take] = wide.lower[done].astype(np.float32)
        out.status[take] = wide.status[done]
    return rows[bad]


def exact_answers(
    stations: FloatArray, ranges: FloatArray, out: MethodOutput, rows: npt.NDArray[np.intp]
) -> MethodOutput:
    """``out`` with the cases ``rows`` answered by the exact evaluation, rounded once.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
        In the compute dtype, the one the answer is rounded to.
    out : MethodOutput
        Modified in place.
    rows : ndarray of int

    Returns
    -------
    MethodOutput
        ``out``.
    """
    if rows.size:
        from roundoff import truth

        up, lo, status = truth.solve_rounded(stations[rows], ranges[rows], dtype=stations.dtype)
        out.upper[rows], out.lower[rows], out.status[rows] = up, lo, status
    return out


def evaluate_marked(
    stations: FloatArray, ranges: FloatArray
) -> tuple[MethodOutput, npt.NDArray[np.bool_]]:
    """The certified fast path in numpy and the cases it leaves to the exact evaluation.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)

    Returns
    -------
    out : MethodOutput
        Correct where the mask is False.
    undecided : ndarray of bool, shape (N,)
    """
    ar = _CertifiedArithmetic(stations.dtype)
    with np.errstate(all="ignore"):
        out, undecided = _frame.solve_marked(ar, stations, ranges)
    lost = np.isnan(out.upper).any(axis=1) | np.isnan(out.lower).any(axis=1)
    return out, undecided | lost | screened(stations, ranges)


@register(
    "certified",
    "frame algorithm in double words with a rigorous error bound; exact where it cannot decide",
    faithful=False,
    degree=0,
    compiled=True,
)
def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches correctly rounded, and the exact status.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    MethodOutput
        The exact solution of these inputs rounded once to their dtype (NaN branches
        where the exact status has no answer).
    """
    return answered(stations, ranges, evaluate_marked)


def staged(
    stations: FloatArray, ranges: FloatArray, marked: Marked
) -> tuple[MethodOutput, npt.NDArray[np.bool_], npt.NDArray[np.intp]]:
    """The fast path of the batch's dtype, then the float64 stage for float32 data.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
        In the compute dtype.
    marked : callable
        The fast path (numpy form or kernel), ``marked(stations, ranges) ->
        (MethodOutput, undecided)``.

    Returns
    -------
    out : MethodOutput
        Correct except in the rows left.
    undecided : ndarray of bool, shape (N,)
        The cases the first fast path left.
    left : ndarray of int
        The cases left to the exact evaluation.
    """
    out, undecided = marked(stations, ranges)
    left = np.flatnonzero(undecided)
    if stations.dtype == np.float32:
        left = through_float64(stations, ranges, out, left, marked)
    return out, undecided, left


def answered(stations: FloatArray, ranges: FloatArray, marked: Marked) -> MethodOutput:
    """Every case correctly rounded: :func:`staged`, then the exact evaluation.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
        In the compute dtype.
    marked : callable
        The fast path, as for :func:`staged`.

    Returns
    -------
    MethodOutput
    """
    out, _, left = staged(stations, ranges, marked)
    return exact_answers(stations, ranges, out, left)


def stage_shares(stations: FloatArray, ranges: FloatArray) -> tuple[float, float]:
    """How much of a batch each stage answers: the share the fast path of the batch's
    dtype leaves, and the share left to the exact evaluation (after the float64 stage,
    for float32 data). The compiled kernel where numba is there, else the numpy form:
    the same cases either way.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
        In the compute dtype.

    Returns
    -------
    tuple of float
        (left by the fast path, left to the exact evaluation), fractions of N.
    """
    import importlib

    st, rg = np.ascontiguousarray(stations), np.ascontiguousarray(ranges)
    try:
        # By name, as the registry loads kernels: the compiled module imports this one.
        compiled = importlib.import_module("roundoff.methods.compiled.certified")
    except ImportError:
        _, undecided, left = staged(st, rg, evaluate_marked)
    else:
        _, undecided, left = compiled.staged(st, rg)
    n = max(st.shape[0], 1)
    return float(undecided.sum()) / n, left.size / n
