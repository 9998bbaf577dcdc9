"""A rigorous lower bound on the range objective's global minimum, by interval
branch and bound: the check that the range truth's certified minimum is the global one.

For f(x) = Σᵢ wᵢ(‖x − aᵢ‖ − rᵢ)² (station weights wᵢ > 0, all 1 unless given) and an
upper bound U on its minimum (f at the truth's point, evaluated with outward rounding),
every x with f(x) ≤ U has |‖x − aᵢ‖ − rᵢ| ≤ √(U/wᵢ) for each i, so it lies in the box
aᵢ ± (rᵢ + √(U/wᵢ)) of every station. That box is split in halves along its widest
side, level by level; a box is dropped once a lower bound of f over it exceeds U − gap.
The lower bound of a box X is the larger of

- the natural interval extension of f over X, and
- the mean-value form f(c) − Σₖ hₖ · max |∂ₖf(X)| (c the centre, hₖ the half-width,
  ∂ₖf(X) = 2 Σᵢ ρᵢ(X) uᵢₖ(X) enclosed with uᵢ = (x − aᵢ)/‖x − aᵢ‖ ∈ [−1, 1]³), which
  is tight to O(h²) at a minimizer, where the natural extension is O(h) loose.

Interval arithmetic is float64 with outward rounding: every +, −, ×, ÷ and √ is
correctly rounded (IEEE 754) and its lower end moved down, its upper end up, by at least
one ulp (:data:`FAST`, over the boxes) or by exactly one (:data:`ONE_ULP`, ``np.nextafter``,
at points), so each interval contains the exact value on every machine.

No box left: min f ≥ U − gap over all of space, and the truth's minimum (≤ U) is the
global one to within gap — **confirmed**. Boxes left when the budget is spent (a flat
valley, where f varies less than gap over a long region; or a second minimum within gap
of the first, as on the two sides of nearly coplanar stations): not confirmed, and the
least lower bound of the boxes left is still a valid lower bound.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
Interval = tuple[FloatArray, FloatArray]

#: The gap a confirmation allows: min f ≥ U − gap with
#: gap = GAP_REL·U + GAP_FLOOR·u·s·√(n U) + GAP_ABS·s² (:func:`confirmation_gap`; s the
#: stations' and ranges' largest magnitude, u float64's unit roundoff). The second term is
#: what float64 intervals resolve: each residual ρᵢ = ‖x − aᵢ‖ − rᵢ is enclosed to a few
#: ulps of s, so f near its minimum to about 2·Σ|ρᵢ|·(a few u·s) — residuals of 1e-7 of
#: the ranges (float32 data without noise) are that close. The third lets ranges exact
#: to rounding (U ≈ 0) confirm at once, f being ≥ 0.
GAP_REL = 1e-8
GAP_FLOOR = 16.0
GAP_ABS = 2.0**-80
#: The budget: halvings at most, and boxes alive at once.
MAX_LEVELS = 240
MAX_BOXES = 16_000

_INF = np.inf


def _next_down(x: Any) -> Any:
    return np.nextafter(x, -_INF)


def _next_up(x: Any) -> Any:
    return np.nextafter(x, _INF)


#: The cheap outward move of a rounded result y: by |y|·2^-52 + 2^-1074, at least one
#: ulp of y (|y|·2^-52 ≥ ulp(y) for a normal y; subnormals are multiples of 2^-1074), and
#: the move itself rounds to a float at least that far, so the exact value, within half
#: an ulp of y, stays inside. Ten times cheaper than ``np.nextafter`` but up to two ulps
#: wide: the boxes' enclosures use it, the centre's value (where the last ulps decide
#: whether a box near the minimum drops) the exact one-ulp move.
_REL = 2.0**-52
_TINY = 2.0**-1074


def _fast_down(x: Any) -> Any:
    return x - (np.abs(x) * _REL + _TINY)


def _fast_up(x: Any) -> Any:
    return x + (np.abs(x) * _REL + _TINY)


Outward = tuple[Callable[[Any], Any], Callable[[Any], Any]]
ONE_ULP: Outward = (_next_down, _next_up)
FAST: Outward = (_fast_down, _fast_up)


def _sub_point(x: Interval, a: Any, w: Outward) -> Interval:
    return w[0](x[0] - a), w[1](x[1] - a)


def _add(x: Interval, y: Interval, w: Outward) -> Interval:
    return w[0](x[0] + y[0]), w[1](x[1] + y[1])


def _sqr(x: Interval, w: Outward) -> Interval:
    lo, hi = x
    a, b = np.abs(lo), np.abs(hi)
    big = w[1](np.maximum(a, b) * np.maximum(a, b))
    small = np.minimum(a, b)
    low = np.where((lo > 0) | (hi < 0), w[0](small * small), 0.0)
    return np.maximum(low, 0.0), big


def _sqrt(x: Interval, w: Outward) -> Interval:
    return np.maximum(w[0](np.sqrt(np.maximum(x[0], 0.0))), 0.0), w[1](np.sqrt(x[1]))


def _mul(x: Interval, y: Interval, w: Outward) -> Interval:
    p = [x[0] * y[0], x[0] * y[1], x[1] * y[0], x[1] * y[1]]
    return w[0](np.minimum.reduce(p)), w[1](np.maximum.reduce(p))


def _div_positive(x: Interval, y: Interval, w: Outward) -> Interval:
    """x / y for y > 0 (its lower end): the quotients at the ends that bound it."""
    lo = np.where(x[0] >= 0, x[0] / y[1], x[0] / y[0])
    hi = np.where(x[1] >= 0, x[1] / y[0], x[1] / y[1])
    return w[0](lo), w[1](hi)


def _terms(lo: FloatArray, hi: FloatArray, a: FloatArray, r: FloatArray, w: Outward) -> Any:
    """Over boxes (B, 3): the residuals ρᵢ = ‖x − aᵢ‖ − rᵢ (B, n), the distances and the
    coordinate differences as intervals."""
    X = (lo[:, None, :], hi[:, None, :])
    D = _sub_point(X, a if a.ndim == 3 else a[None, :, :], w)
    sq = _sqr(D, w)
    s = (sq[0][..., 0], sq[1][..., 0])
    for k in (1, 2):
        s = _add(s, (sq[0][..., k], sq[1][..., k]), w)
    d = _sqrt(s, w)
    rho = _sub_point(d, r if r.ndim == 2 else r[None, :], w)
    return rho, d, D


def _weighed(x: Interval, wt: Any, w: Outward) -> Interval:
    """x times weights wt ≥ 0 (each product moved outward); x itself where wt is None."""
    if wt is None:
        return x
    return w[0](x[0] * wt), w[1](x[1] * wt)


def _sum_sq(rho: Interval, w: Outward, wt: Any = None) -> Interval:
    sq = _weighed(_sqr(rho, w), wt, w)
    f = (sq[0][:, 0], sq[1][:, 0])
    for i in range(1, sq[0].shape[1]):
        f = _add(f, (sq[0][:, i], sq[1][:, i]), w)
    return f


def objective_bounds(
    lo: FloatArray, hi: FloatArray, a: FloatArray, r: FloatArray, wt: Any = None
) -> Interval:
    """The natural interval extension of f over boxes.

    Parameters
    ----------
    lo, hi : ndarray, shape (B, 3)
        The boxes' corners (a point where lo = hi).
    a : ndarray, shape (n, 3) or (B, n, 3)
        Stations (of every box, or of each).
    r : ndarray, shape (n,) or (B, n)
        Ranges.
    wt : ndarray, shape (n,) or (B, n), optional
        Station weights (default all 1).

    Returns
    -------
    (ndarray, ndarray), shapes (B,)
        Enclosures [f_lo, f_hi] of f over each box.
    """
    return _sum_sq(_terms(lo, hi, a, r, ONE_ULP)[0], ONE_ULP, wt)


def lower_bounds(
    lo: FloatArray,
    hi: FloatArray,
    a: FloatArray,
    r: FloatArray,
    threshold: Any = None,
    wt: Any = None,
) -> FloatArray:
    """A lower bound of f over each box: the natural extension or the mean-value form,
    whichever is higher (module docstring).

    Parameters
    ----------
    lo, hi : ndarray, shape (B, 3)
    a : ndarray, shape (n, 3) or (B, n, 3)
    r : ndarray, shape (n,) or (B, n)
    threshold : float or ndarray, shape (B,), optional
        Where the natural extension already exceeds it, the mean-value form is not
        computed (the box is dropped either way).
    wt : ndarray, shape (n,) or (B, n), optional
        Station weights (default all 1).

    Returns
    -------
    ndarray, shape (B,)
    """
    rho, d, D = _terms(lo, hi, a, r, FAST)
    natural = _sum_sq(rho, FAST, wt)[0]
    if threshold is None:
        sel = np.arange(lo.shape[0])
    else:
        sel = np.flatnonzero(~(natural > threshold))
    if sel.size == 0:
        return natural
    lo, hi = lo[sel], hi[sel]
    a = a[sel] if a.ndim == 3 else a
    r = r[sel] if r.ndim == 2 else r
    wt = wt[sel] if wt is not None and wt.ndim == 2 else wt
    rho = (rho[0][sel], rho[1][sel])
    d = (d[0][sel], d[1][sel])
    D = (D[0][sel], D[1][sel])
    c = 0.5 * lo + 0.5 * hi
    c = np.minimum(np.maximum(c, lo), hi)
    fc = objective_bounds(c, c, a, r, wt)[0]
    h = _fast_up(np.maximum(c - lo, hi - c))
    slope = np.zeros(lo.shape[0])
    positive = d[0] > 0
    safe = (np.where(positive, d[0], 1.0), np.where(positive, d[1], 1.0))
    for k in range(3):
        u = _div_positive((D[0][..., k], D[1][..., k]), safe, FAST)
        u = (np.where(positive, np.maximum(u[0], -1.0), -1.0),
             np.where(positive, np.minimum(u[1], 1.0), 1.0))  # fmt: skip
        g = _weighed(_mul(rho, u, FAST), wt, FAST)
        gk = (g[0][:, 0], g[1][:, 0])
        for i in range(1, g[0].shape[1]):
            gk = _add(gk, (g[0][:, i], g[1][:, i]), FAST)
        top = _fast_up(2.0 * np.maximum(np.abs(gk[0]), np.abs(gk[1])))
        slope = _fast_up(slope + _fast_up(h[:, k] * top))
    out = natural.copy()
    out[sel] = np.maximum(natural[sel], _next_down(fc - slope))
    return out


def confirmation_gap(upper: float, size: float, n: int) -> float:
    """How far below ``upper`` a confirmation bounds the minimum (the constants above).

    Parameters
    ----------
    upper : float
        U, the upper bound on the candidate's objective.
    size : float
        s, the stations' and ranges' largest magnitude.
    n : int
        Stations.

    Returns
    -------
    float
    """
    u = float(np.finfo(np.float64).eps) / 2
    floor = GAP_FLOOR * u * size * float(np.sqrt(n * max(upper, 0.0)))
    return GAP_REL * upper + floor + GAP_ABS * size * size


@dataclass(frozen=True)
class LowerBound:
    """The outcome for one case: ``lower`` ≤ min f over all of space (rigorous), the
    upper bound ``upper`` it was compared with, ``confirmed`` (no box left: min f ≥
    upper − gap), the ``levels`` of halving and the most ``boxes`` alive at once."""

    lower: float
    upper: float
    confirmed: bool
    levels: int
    boxes: int


def range_lower_bound(
    stations: npt.ArrayLike,
    ranges: npt.ArrayLike,
    point: npt.ArrayLike,
    *,
    max_levels: int = MAX_LEVELS,
    max_boxes: int = MAX_BOXES,
    weights: npt.ArrayLike | None = None,
) -> LowerBound:
    """Confirm (or not) that f(point) is within the gap of f's global minimum.

    Parameters
    ----------
    stations : array-like, shape (n, 3)
        The data as the solvers saw it (float32 data exactly in float64).
    ranges : array-like, shape (n,)
    point : array-like, shape (3,)
        A candidate minimizer (the range truth's, rounded to float64).
    max_levels, max_boxes : int
        The budget (module docstring).
    weights : array-like, shape (n,), optional
        Station weights wᵢ in (0, 1] of the objective (default all 1).

    Returns
    -------
    LowerBound
    """
    a = np.asarray(stations, dtype=np.float64)
    r = np.asarray(ranges, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] == 0 or r.shape != (a.shape[0],):
        raise ValueError(f"stations (n, 3) and ranges (n,) needed, got {a.shape}, {r.shape}")
    p = np.asarray(point, dtype=np.float64).reshape(1, 3)
    wt = None if weights is None else np.asarray(weights, dtype=np.float64)[None]
    return range_lower_bounds(
        a[None], r[None], p, max_levels=max_levels, max_boxes=max_boxes, weights=wt
    )[0]


def range_lower_bounds(
    stations: npt.ArrayLike,
    ranges: npt.ArrayLike,
    points: npt.ArrayLike,
    *,
    max_levels: int = MAX_LEVELS,
    max_boxes: int = MAX_BOXES,
    weights: npt.ArrayLike | None = None,
) -> list[LowerBound]:
    """:func:`range_lower_bound` for a batch of cases at once (their boxes in one array;
    the same outcome per case as one at a time).

    Parameters
    ----------
    stations : array-like, shape (N, n, 3)
    ranges : array-like, shape (N, n)
    points : array-like, shape (N, 3)
    max_levels, max_boxes : int
        The budget, per case.
    weights : array-like, shape (N, n), optional
        Station weights wᵢ in (0, 1] (default all 1). The gap stays the unweighted one:
        with wᵢ ≤ 1, Σwᵢ|ρᵢ| ≤ √(nU) still bounds what float64 resolves.

    Returns
    -------
    list of LowerBound
        One per case; NaN bounds, not confirmed, for a case with a non-finite input.
    """
    a = np.asarray(stations, dtype=np.float64)
    r = np.asarray(ranges, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    bad = a.ndim != 3 or a.shape[2] != 3 or a.shape[1] == 0
    if bad or r.shape != a.shape[:2] or p.shape != (a.shape[0], 3):
        raise ValueError(
            f"stations (N, n, 3), ranges (N, n), points (N, 3) needed, got {a.shape}, "
            f"{r.shape}, {p.shape}"
        )
    N = a.shape[0]
    wt = np.ones_like(r) if weights is None else np.asarray(weights, dtype=np.float64)
    if wt.shape != r.shape or not (wt > 0).all() or not (wt <= 1).all():
        raise ValueError(f"weights must be in (0, 1] with the ranges' shape {r.shape}")
    out: list[LowerBound | None] = [None] * N
    finite: npt.NDArray[np.bool_] = np.asarray(
        np.isfinite(a).all(axis=(1, 2)) & np.isfinite(r).all(axis=1) & np.isfinite(p).all(1)
    )
    U = np.full(N, np.nan)
    thr = np.full(N, np.nan)
    lo = np.full((N, 3), np.nan)
    hi = np.full((N, 3), np.nan)
    with np.errstate(over="ignore", invalid="ignore"):
        for c in np.flatnonzero(finite).tolist():
            wc = None if weights is None else wt[c]
            U[c] = float(objective_bounds(p[c : c + 1], p[c : c + 1], a[c], r[c], wc)[1][0])
            size = max(float(np.abs(a[c]).max()), float(np.abs(r[c]).max()), 1e-300)
            thr[c] = U[c] - confirmation_gap(U[c], size, a.shape[1])
            per = U[c] if weights is None else _next_up(U[c] / wt[c])  # U/wᵢ, rounded up
            reach = _next_up(r[c] + _next_up(np.sqrt(per)))
            lo[c] = _next_down(a[c] - reach[:, None]).max(axis=0)
            hi[c] = _next_up(a[c] + reach[:, None]).min(axis=0)
    for c in range(N):
        if not finite[c]:
            out[c] = LowerBound(float("nan"), float("nan"), False, 0, 0)
        elif not (np.isfinite(lo[c]).all() and np.isfinite(hi[c]).all()):
            out[c] = LowerBound(0.0, float(U[c]), False, 0, 0)
        elif (lo[c] > hi[c]).any():
            # The stations' boxes do not meet: no x has f(x) ≤ U (only outward rounding
            # can put the point's own f above U).
            out[c] = LowerBound(max(float(thr[c]), 0.0), float(U[c]), True, 0, 0)
    todo = np.array([c for c in range(N) if out[c] is None], dtype=np.int64)
    with np.errstate(over="ignore", invalid="ignore"):
        for c, res in _branch_and_bound(
            lo[todo], hi[todo], todo, a, r, None if weights is None else wt, U, thr,
            max_levels, max_boxes,
        ):  # fmt: skip
            out[c] = res
    return [o for o in out if o is not None]


def _branch_and_bound(
    lo: FloatArray, hi: FloatArray, case: npt.NDArray[np.int64], a: FloatArray, r: FloatArray,
    wt: FloatArray | None, U: FloatArray, thr: FloatArray, max_levels: int, max_boxes: int,
) -> list[tuple[int, LowerBound]]:  # fmt: skip
    """Halve every box left along its widest side until a case has none left or its
    budget is spent; per case the least lower bound of its boxes left (U − gap if none)."""
    done: list[tuple[int, LowerBound]] = []
    active = set(case.tolist())
    most = dict.fromkeys(active, 1)
    for level in range(max_levels + 1):
        if not active:
            break
        lb = lower_bounds(lo, hi, a[case], r[case], thr[case], None if wt is None else wt[case])
        keep = ~(lb > thr[case])
        lo, hi, lb, case = lo[keep], hi[keep], lb[keep], case[keep]
        count = np.bincount(case, minlength=a.shape[0])
        stop = set()
        for c in list(active):
            if count[c] == 0:
                done.append(
                    (c, LowerBound(max(float(thr[c]), 0.0), float(U[c]), True, level, most[c]))
                )
                stop.add(c)
            elif level == max_levels or 2 * count[c] > max_boxes:
                least = max(float(lb[case == c].min()), 0.0)
                done.append((c, LowerBound(least, float(U[c]), False, level, most[c])))
                stop.add(c)
        active -= stop
        if stop:
            alive = np.isin(case, np.fromiter(active, dtype=np.int64, count=len(active)))
            lo, hi, case = lo[alive], hi[alive], case[alive]
        if not active:
            break
        k = np.argmax(hi - lo, axis=1)
        rows = np.arange(lo.shape[0])
        mid = 0.5 * lo[rows, k] + 0.5 * hi[rows, k]
        lo2, hi2 = lo.copy(), hi.copy()
        hi[rows, k] = mid
        lo2[rows, k] = mid
        lo, hi = np.concatenate([lo, lo2]), np.concatenate([hi, hi2])
        case = np.concatenate([case, case])
        for c in active:
            most[c] = max(most[c], 2 * int(count[c]))
    return done
