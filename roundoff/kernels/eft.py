"""Error-free transformations and double-word arithmetic in one working precision.

A double-word number is a pair (hi, lo) of arrays of one dtype with
|lo| ≤ ulp(hi)/2, carrying about twice the dtype's precision. Everything here
runs in the dtype of its arguments (numpy has no fused multiply-add, so
products are split by Dekker's method). References: T. J. Dekker, "A
floating-point technique for extending the available precision", Numer.
Math. 18 (1971); D. E. Knuth, TAOCP vol. 2 (TwoSum); M. Joldes, J.-M. Muller,
V. Popescu, "Tight and rigorous error bounds for basic building blocks of
double-word arithmetic", ACM TOMS 44 (2017).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.floating[Any]]
DW = tuple[Array, Array]


def two_sum(a: Array, b: Array) -> DW:
    """Knuth's TwoSum: s + e = a + b exactly, s = fl(a + b).

    Parameters
    ----------
    a, b : ndarray
        One float dtype.

    Returns
    -------
    DW
        (s, e).
    """
    s = a + b
    bb = s - a
    e = (a - (s - bb)) + (b - bb)
    return s, e


def fast_two_sum(a: Array, b: Array) -> DW:
    """Dekker's FastTwoSum: s + e = a + b exactly when |a| ≥ |b|.

    Parameters
    ----------
    a, b : ndarray
        One float dtype, |a| ≥ |b| elementwise.

    Returns
    -------
    DW
        (s, e).
    """
    s = a + b
    e = b - (s - a)
    return s, e


def _splitter(dtype: np.dtype[Any]) -> float:
    return float(2 ** ((np.finfo(dtype).nmant + 2) // 2) + 1)  # 4097 for float32


def split(a: Array) -> DW:
    """Veltkamp/Dekker splitting: a = hi + lo, each of half the precision.

    Parameters
    ----------
    a : ndarray

    Returns
    -------
    DW
        (hi, lo).
    """
    c = a * _splitter(a.dtype)
    hi = c - (c - a)
    return hi, a - hi


def two_prod(a: Array, b: Array) -> DW:
    """Dekker's TwoProduct: p + e = a · b exactly, p = fl(a · b), barring under/overflow.

    Parameters
    ----------
    a, b : ndarray
        One float dtype.

    Returns
    -------
    DW
        (p, e).
    """
    p = a * b
    ah, al = split(a)
    bh, bl = split(b)
    e = ((ah * bh - p) + ah * bl + al * bh) + al * bl
    return p, e


def dw(a: Array) -> DW:
    """A single-word value as a double-word one.

    Parameters
    ----------
    a : ndarray

    Returns
    -------
    DW
        (a, 0).
    """
    return a, np.zeros_like(a)


def add(x: DW, y: DW) -> DW:
    """x + y, Joldes, Muller & Popescu's accurate double-word sum.

    Parameters
    ----------
    x, y : DW

    Returns
    -------
    DW
    """
    s, e = two_sum(x[0], y[0])
    t, f = two_sum(x[1], y[1])
    e = e + t
    s, e = fast_two_sum(s, e)
    e = e + f
    return fast_two_sum(s, e)


def neg(x: DW) -> DW:
    """-x, exactly.

    Parameters
    ----------
    x : DW

    Returns
    -------
    DW
    """
    return -x[0], -x[1]


def sub(x: DW, y: DW) -> DW:
    """x - y.

    Parameters
    ----------
    x, y : DW

    Returns
    -------
    DW
    """
    return add(x, neg(y))


def mul(x: DW, y: DW) -> DW:
    """x · y in double-word arithmetic.

    Parameters
    ----------
    x, y : DW

    Returns
    -------
    DW
    """
    p, e = two_prod(x[0], y[0])
    e = e + (x[0] * y[1] + x[1] * y[0])
    return fast_two_sum(p, e)


def scale(x: DW, k: Array | float) -> DW:
    """x · k for k a power of two (exact barring over- or underflow).

    Parameters
    ----------
    x : DW
    k : ndarray or float
        A power of two.

    Returns
    -------
    DW
    """
    return x[0] * k, x[1] * k


def div(x: DW, y: DW) -> DW:
    """x / y: the single-word quotient and two corrections from the exact remainders.

    Parameters
    ----------
    x, y : DW

    Returns
    -------
    DW
    """
    q1: Array = x[0] / y[0]
    r = sub(x, mul(dw(q1), y))
    q2: Array = r[0] / y[0]
    r = sub(r, mul(dw(q2), y))
    q3: Array = r[0] / y[0]
    return add(fast_two_sum(q1, q2), dw(q3))


def sqrt(x: DW) -> DW:
    """Square root of x ≥ 0, in double-word arithmetic.

    Parameters
    ----------
    x : DW

    Returns
    -------
    DW
        sqrt(x); 0 where x ≤ 0.
    """
    pos = x[0] > 0
    a = np.where(pos, x[0], 1)
    s = np.sqrt(a)
    r = sub((a, np.where(pos, x[1], 0)), mul(dw(s), dw(s)))
    c = r[0] / (s * 2)
    hi, lo = fast_two_sum(s, c)
    return np.where(pos, hi, 0), np.where(pos, lo, 0)


def to_single(x: DW) -> Array:
    """The double-word value rounded to one word.

    Parameters
    ----------
    x : DW

    Returns
    -------
    ndarray
        hi + lo rounded once.
    """
    return x[0] + x[1]
