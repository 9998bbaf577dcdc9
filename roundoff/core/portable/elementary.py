"""log, log2, exp2, power, sin and cos from correctly rounded operations only (see the
package's docstring); log-spaced sweep values with exact decades."""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

_LN2 = 0.6931471805599453  # ln 2, rounded to float64
_LOG2E = 1.4426950408889634  # 1 / ln 2
_SQRT_HALF = 0.7071067811865476
_TWO_OVER_PI = 0.6366197723675814
# π/2 split into pieces of 33 significant bits (fdlibm's rem_pio2 constants), so
# k · piece is exact for |k| < 2^20 and the reduction x - k π/2 loses nothing.
_PIO2 = (
    1.57079632673412561417e00,
    6.07710050630396597660e-11,
    2.02226624871116645580e-21,
    8.47842766036889956997e-32,
)
#: Largest |x| the trigonometric functions accept (the reduction stays exact below it).
TRIG_LIMIT = 2.0**19


def _horner(z: FloatArray, coefficients: tuple[float, ...]) -> FloatArray:
    """c0 + z (c1 + z (c2 + …)), evaluated innermost first, in z's dtype."""
    typed = _typed(coefficients, z.dtype)
    acc = z * typed[-1]
    acc += typed[-2]
    for c in typed[-3::-1]:
        acc *= z
        acc += c
    return acc


_TYPED: dict[tuple[tuple[float, ...], np.dtype[Any]], tuple[Any, ...]] = {}


def _typed(coefficients: tuple[float, ...], dtype: np.dtype[Any]) -> tuple[Any, ...]:
    """The coefficients as scalars of ``dtype`` (each rounded once), cached."""
    key = (coefficients, dtype)
    if key not in _TYPED:
        _TYPED[key] = tuple(dtype.type(c) for c in coefficients)
    return _TYPED[key]


# Taylor coefficients (exact rationals rounded once): truncation below 1e-19 on the
# reduced ranges used (|s| ≤ 0.172 for log, |t| ≤ 0.347 for exp2, |r| ≤ π/4 for sin/cos).
_ATANH = tuple(1 / (2 * k + 1) for k in range(13))
_EXP = tuple(1 / math.factorial(n) for n in range(19))
_SIN = tuple((-1) ** k / math.factorial(2 * k + 1) for k in range(10))
_COS = tuple((-1) ** k / math.factorial(2 * k) for k in range(10))


def log(x: npt.ArrayLike) -> FloatArray:
    """Natural logarithm, elementwise, float64 (NaN below 0, -inf at 0, inf at inf).

    Parameters
    ----------
    x : array-like

    Returns
    -------
    ndarray of float64
        Within a few ulps of ln x; the same bits on every machine.
    """
    return log_in(np.asarray(x, dtype=np.float64))


# ln 2 split so that k · hi is exact for the exponents k that occur (fdlibm's split for
# float64; 355/512 for float32).
_LN2_SPLIT = {
    np.dtype(np.float64): (6.93147180369123816490e-01, 1.90821492927058770002e-10),
    np.dtype(np.float32): (0.693359375, -2.12194440e-4),
}


#: Just below ln(largest float): e^y is taken as inf from here on.
_EXP_TOP = {np.dtype(np.float64): 709.78, np.dtype(np.float32): 88.72}


def _log_parts(a: npt.NDArray[Any]) -> tuple[npt.NDArray[Any], npt.NDArray[Any], Any]:
    """x = 2^e · m with m in [1/√2, √2) (exact), and ln m by the atanh series, in a's dtype.

    Returns (finite and positive, e, ln m); the other entries are those of x = 1.
    """
    f = a.dtype.type
    ok = np.isfinite(a) & (a > 0)
    m, e = np.frexp(np.where(ok, a, f(1)))
    low = m < f(_SQRT_HALF)
    m = np.where(low, m * f(2), m)
    s = (m - f(1)) / (m + f(1))  # m - 1 is exact (Sterbenz)
    ln_m = f(2) * s * _horner(s * s, _ATANH)
    return ok, (e - low).astype(a.dtype), ln_m


def log_in(x: npt.NDArray[Any]) -> npt.NDArray[Any]:
    """Natural logarithm in the array's own dtype (float32 stays float32), elementwise.

    Every operation and constant is in the dtype, for evaluations that must run in their
    working precision; :func:`log` is its float64 case.

    Parameters
    ----------
    x : ndarray of float32 or float64

    Returns
    -------
    ndarray of x's dtype
    """
    a = np.asarray(x)
    f = a.dtype.type
    ok, e, ln_m = _log_parts(a)
    out = e * f(_LN2) + ln_m
    with np.errstate(divide="ignore", invalid="ignore"):
        special = np.where(a == 0, f(-np.inf), np.where(a > 0, a, f(np.nan)))
    return np.where(ok, out, special).astype(a.dtype)


def exp_in(y: npt.NDArray[Any]) -> npt.NDArray[Any]:
    """e^y in the array's own dtype (float32 stays float32), elementwise.

    Parameters
    ----------
    y : ndarray of float32 or float64

    Returns
    -------
    ndarray of y's dtype
        0 below the subnormal range, inf above the range, NaN for NaN.
    """
    b = np.asarray(y)
    f = b.dtype.type
    hi, lo = (f(c) for c in _LN2_SPLIT[b.dtype])
    top = f(_EXP_TOP[b.dtype])
    c = np.clip(np.where(np.isfinite(b), b, f(0)), -top * f(1.25), top)
    k = np.rint(c * f(_LOG2E))
    r = (c - k * hi) - k * lo
    out = np.ldexp(_horner(r, _EXP), k.astype(np.int32))
    with np.errstate(over="ignore"):
        out = np.where(b >= top, f(np.inf), out)
    return np.where(np.isfinite(b), out, np.where(b > 0, f(np.inf), np.where(b < 0, f(0), b)))


def log2(x: npt.ArrayLike) -> FloatArray:
    """Base-2 logarithm, elementwise, float64; exact on powers of two.

    Parameters
    ----------
    x : array-like

    Returns
    -------
    ndarray of float64
    """
    a = np.asarray(x, dtype=np.float64)
    ok, e, ln_m = _log_parts(a)
    # Where x is not finite and positive, log's special values (computed here: calling
    # log would compute every finite entry's series a second time).
    with np.errstate(divide="ignore", invalid="ignore"):
        special = np.where(a == 0, -np.inf, np.where(a > 0, a, np.nan))
    return np.where(ok, e + ln_m * _LOG2E, special)


def exp2(y: npt.ArrayLike) -> FloatArray:
    """2^y, elementwise, float64 (0 below the subnormal range, inf above the range).

    Parameters
    ----------
    y : array-like

    Returns
    -------
    ndarray of float64
    """
    b = np.asarray(y, dtype=np.float64)
    finite = np.isfinite(b)
    c = np.clip(np.where(finite, b, 0.0), -1100.0, 1100.0)
    k = np.rint(c)
    t = (c - k) * _LN2  # c - k is exact
    frac = _horner(t, _EXP)
    out = np.ldexp(frac, k.astype(np.int64))
    return np.where(finite, out, np.where(b > 0, np.inf, np.where(b < 0, 0.0, b)))


def power(base: float, y: npt.ArrayLike) -> FloatArray:
    """base^y for a positive scalar base, elementwise (``10.0 ** y`` without ``pow``).

    Parameters
    ----------
    base : float
        Positive and finite.
    y : array-like

    Returns
    -------
    ndarray of float64
    """
    if not (np.isfinite(base) and base > 0):
        raise ValueError(f"base must be positive and finite, got {base}")
    return exp2(np.asarray(y, dtype=np.float64) * float(log2(base)))


def _ten_to(k: int) -> Fraction:
    """10^k as an exact rational."""
    return Fraction(10**k) if k >= 0 else Fraction(1, 10**-k)


def _decade(x: float) -> int | None:
    """k if x is 10^k correctly rounded, else None."""
    if not (x > 0 and math.isfinite(x)):
        return None
    _, e = math.frexp(x)
    k = round(e * 0.30103)  # log10(2): a first guess, checked exactly below
    for j in (k - 1, k, k + 1):
        if float(_ten_to(j)) == x:
            return j
    return None


def log_spaced(start: float, stop: float, points: int) -> list[float]:
    """``points`` values from start to stop, evenly spaced in the logarithm.

    The ends are exact. Where both ends are powers of ten (as floats) and the step is a
    whole number of decades, every value is 10^k correctly rounded; otherwise the
    inner values are :func:`exp2` of evenly spaced :func:`log2`'s.

    Parameters
    ----------
    start, stop : float
        Positive and finite.
    points : int
        At least 1.

    Returns
    -------
    list of float
    """
    if points == 1:
        return [float(start)]
    ks, kt = _decade(start), _decade(stop)
    if ks is not None and kt is not None and (kt - ks) % (points - 1) == 0:
        step = (kt - ks) // (points - 1)
        return [float(_ten_to(ks + i * step)) for i in range(points)]
    l0, l1 = float(log2(start)), float(log2(stop))
    t = np.arange(points, dtype=np.float64) / (points - 1)
    inner = exp2(l0 + t * (l1 - l0))
    return [float(start), *(float(v) for v in inner[1:-1]), float(stop)]


def sin_cos(x: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """sin x and cos x, elementwise, float64, for |x| ≤ :data:`TRIG_LIMIT`.

    Parameters
    ----------
    x : array-like
        Radians.

    Returns
    -------
    tuple of ndarray of float64
        (sin x, cos x); NaN where |x| exceeds the limit or x is not finite.
    """
    a = np.asarray(x, dtype=np.float64)
    ok = np.abs(a) <= TRIG_LIMIT
    a0 = np.where(ok, a, 0.0)
    k = np.rint(a0 * _TWO_OVER_PI)
    r = a0
    for piece in _PIO2:
        r = r - k * piece
    z = r * r
    s = r * _horner(z, _SIN)
    c = _horner(z, _COS)
    q = np.mod(k, 4.0)
    sin_x = np.where(q == 0, s, np.where(q == 1, c, np.where(q == 2, -s, -c)))
    cos_x = np.where(q == 0, c, np.where(q == 1, -s, np.where(q == 2, -c, s)))
    return np.where(ok, sin_x, np.nan), np.where(ok, cos_x, np.nan)


def sin(x: npt.ArrayLike) -> FloatArray:
    """sin x, elementwise (see :func:`sin_cos`).

    Parameters
    ----------
    x : array-like
        Radians, |x| ≤ :data:`TRIG_LIMIT`.

    Returns
    -------
    ndarray of float64
    """
    return sin_cos(x)[0]


def cos(x: npt.ArrayLike) -> FloatArray:
    """cos x, elementwise (see :func:`sin_cos`).

    Parameters
    ----------
    x : array-like
        Radians, |x| ≤ :data:`TRIG_LIMIT`.

    Returns
    -------
    ndarray of float64
    """
    return sin_cos(x)[1]
