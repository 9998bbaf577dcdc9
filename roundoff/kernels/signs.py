"""Robust signs of B1, B2 and D4 (docs/methods.md#robust-signs): a filter, then exact integers.

Each quantity is a polynomial in the twelve input floats. It is evaluated in
the working dtype together with a bound on its rounding error; where
|value| exceeds the bound the computed sign is certain. Only the cases the
filter cannot decide (|value| within the bound, or magnitudes so small or
large that underflow or overflow could void the bound) are evaluated
exactly, as integers (Shewchuk's filter-then-exact approach).

The bound: an expression of +, -, × whose longest path from an input to the
result has k operations satisfies |fl(f) - f| ≤ γ_k M, where M is f with
every input replaced by its absolute value and every - by + (Higham,
Accuracy and Stability of Numerical Algorithms, §3.1), γ_k = k u / (1 - k u).
M itself is computed in floating point, so the filter uses 2 k u M̂ ≥ γ_k M
for k u ≤ 1/4.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core.background import COMPILES
from roundoff.truth import exact
from roundoff.truth.dyadic import scaled_integers

FloatArray = npt.NDArray[np.floating[Any]]
SignArray = npt.NDArray[np.int8]

# Longest operation paths (with margin): p2 - p1 (1), squares (2), sums of
# three (4), ± r² (6), products of two such (7), the difference (8); D4 adds
# one product and two sums on top of B1, B2 (11).
_DEPTH_B = 10
_DEPTH_D4 = 14


def _trusted(m: FloatArray, value: FloatArray, depth: int) -> npt.NDArray[np.bool_]:
    info = np.finfo(m.dtype)
    u = float(info.eps) / 2
    bound = 2.0 * depth * u * m
    # Below this magnitude underflow may have corrupted the bound; above the
    # overflow threshold M̂ is inf. Both go to the exact evaluation.
    tiny = float(info.tiny) * 2.0**60
    return (np.abs(value) > bound) & (m > tiny) & np.isfinite(m)


def _filtered(stations: FloatArray, ranges: FloatArray) -> dict[str, FloatArray]:
    """Float values and absolute-value magnitudes of B1, B2 (doubled) and D4."""
    P = np.ascontiguousarray(np.moveaxis(stations, 0, -1))  # (3, 3, N): contiguous rows
    R = np.ascontiguousarray(ranges.T)
    p1, p2, p3 = P[0], P[1], P[2]
    v1 = p2 - p1
    v2 = p3 - p1
    a1 = np.abs(p2) + np.abs(p1)
    a2 = np.abs(p3) + np.abs(p1)

    def dot(x: FloatArray, y: FloatArray) -> FloatArray:
        return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]

    s12, s13, g = dot(v1, v1), dot(v2, v2), dot(v1, v2)
    m12, m13, mg = dot(a1, a1), dot(a2, a2), dot(a1, a2)
    r = R * R
    E1 = s12 + r[0] - r[1]
    E2 = s13 + r[0] - r[2]
    mE1 = m12 + r[0] + r[1]
    mE2 = m13 + r[0] + r[2]
    b2 = s12 * E2 - E1 * g
    b1 = g * E2 - E1 * s13
    mb2 = m12 * mE2 + mE1 * mg
    mb1 = mg * mE2 + mE1 * m13
    # 4 D4 = 4 s14 (s12 s13 - g²) + E1 b1 - E2 b2 (Gram determinant, exact identity).
    D3g = s12 * s13 - g * g
    mD3g = m12 * m13 + mg * mg
    F = 4 * r[0] * D3g + E1 * b1 - E2 * b2
    mF = 4 * r[0] * mD3g + mE1 * mb1 + mE2 * mb2
    return {"b1": b1, "b2": b2, "F": F, "mb1": mb1, "mb2": mb2, "mF": mF}


def _exact(stations: FloatArray, ranges: FloatArray) -> exact.Quantities:
    n = stations.shape[0]
    ints, _ = scaled_integers(np.concatenate([stations.reshape(n, 9), ranges], axis=1))
    p = [tuple(ints[:, 3 * i + j] for j in range(3)) for i in range(3)]
    r = tuple(ints[:, 9 + j] for j in range(3))
    return exact.quantities(p[0], p[1], p[2], r)  # type: ignore[arg-type]


def _int_sign(x: npt.NDArray[np.object_]) -> SignArray:
    return np.asarray(np.sign(x), dtype=np.int8)


def robust_signs(
    stations: FloatArray, ranges: FloatArray
) -> tuple[SignArray, SignArray, SignArray, npt.NDArray[np.bool_]]:
    """Exact signs (-1, 0, 1) of B1, B2 and D4 for N finite cases.

    A floating-point filter in the inputs' dtype decides most cases; the exact
    integer evaluation the rest.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
        One float dtype, finite.

    Returns
    -------
    sign_B1, sign_B2, sign_D4 : ndarray of int8, shape (N,)
    exact_used : ndarray of bool, shape (N,)
        The cases the filter left to the exact evaluation.
    """
    with np.errstate(all="ignore"):
        f = _filtered(stations, ranges)
        ok1 = _trusted(f["mb1"], f["b1"], _DEPTH_B)
        ok2 = _trusted(f["mb2"], f["b2"], _DEPTH_B)
        okF = _trusted(f["mF"], f["F"], _DEPTH_D4)
    s1 = np.sign(f["b1"]).astype(np.int8)
    s2 = np.sign(f["b2"]).astype(np.int8)
    sF = np.sign(f["F"]).astype(np.int8)
    need = ~(ok1 & ok2 & okF)
    if need.any():
        q = _exact(stations[need], ranges[need])
        s1[need] = np.where(ok1[need], s1[need], _int_sign(q.b1))
        s2[need] = np.where(ok2[need], s2[need], _int_sign(q.b2))
        sF[need] = np.where(okF[need], sF[need], _int_sign(q.F))
    return s1, s2, sF, need


def _cross_component_certain(s: FloatArray, i: int, j: int) -> npt.NDArray[np.bool_]:
    """Where the (i, j) component of (p2 - p1) × (p3 - p1) is certainly nonzero,
    for stations s (N, 3, 3) in their float dtype (filter of depth 3: difference,
    product, difference, with margin)."""
    # One-dimensional (strided) views only: numpy loops over a length-3 inner axis slowly.
    xi, xj = [s[:, k, i] for k in range(3)], [s[:, k, j] for k in range(3)]
    with np.errstate(all="ignore"):
        c = (xi[1] - xi[0]) * (xj[2] - xj[0]) - (xj[1] - xj[0]) * (xi[2] - xi[0])
        ai = [np.abs(x) for x in xi]
        aj = [np.abs(x) for x in xj]
        m = (ai[1] + ai[0]) * (aj[2] + aj[0]) + (aj[1] + aj[0]) * (ai[2] + ai[0])
    return _trusted(m, c, 4)


def _filter_decides(st: FloatArray) -> npt.NDArray[np.bool_]:
    """Where some cross component is certainly nonzero: compiled, or in numpy."""
    try:
        from roundoff.kernels.signs_compiled import certainly_not_collinear
    except ImportError:  # no numba: the same filter in numpy
        return filter_decides_numpy(st)
    dt = st.dtype.type
    key = ("signs", st.dtype.name)
    if not COMPILES.ready(key, lambda: certainly_not_collinear(_tiny_batch(dt))):
        return filter_decides_numpy(st)  # the same decisions while the kernel compiles
    return certainly_not_collinear(st)


def _tiny_batch(dt: type) -> FloatArray:
    """One well-shaped case in dtype ``dt`` (what compiling the filter runs on)."""
    return np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], dtype=dt)


def filter_decides_numpy(st: FloatArray) -> npt.NDArray[np.bool_]:
    """The float filter of :func:`exactly_degenerate` in numpy (the reference).

    Parameters
    ----------
    st : ndarray, shape (N, 3, 3)
        float32 or float64 stations.

    Returns
    -------
    ndarray of bool, shape (N,)
        True where some component of (p2 - p1) × (p3 - p1) is certainly nonzero.
    """
    decided = _cross_component_certain(st, 0, 1)
    for i, j in ((1, 2), (2, 0)):
        rest = np.flatnonzero(~decided)
        if not rest.size:
            break
        decided[rest] = _cross_component_certain(st[rest], i, j)
    return decided


def exactly_degenerate(stations: FloatArray) -> npt.NDArray[np.bool_]:
    """Where three stations are exactly collinear or coincident.

    The test is (p2 - p1) × (p3 - p1) = 0 on the exact binary numbers the floats
    hold, decided by a floating-point filter with a rigorous bound, one component
    at a time on the cases still undecided, and exactly in integers where the
    filter cannot decide: a property of the input, not of any method.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        Finite floats of any float dtype.

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    st = np.asarray(stations)
    if st.dtype not in (np.float32, np.float64):
        st = st.astype(np.float64)
    # The filter runs in the data's own dtype (its bound holds in any precision); the
    # compiled form makes the same decisions (tests/test_compiled.py).
    undecided = np.flatnonzero(~_filter_decides(st))
    out = np.zeros(st.shape[0], dtype=bool)
    if undecided.size:
        k = undecided.size
        ints, _ = scaled_integers(st[undecided].astype(np.float64).reshape(k, 9))
        q = [tuple(ints[:, 3 * p + r] for r in range(3)) for p in range(3)]
        w1 = tuple(q[1][r] - q[0][r] for r in range(3))
        w2 = tuple(q[2][r] - q[0][r] for r in range(3))
        zero = np.ones(k, dtype=bool)
        for i, j in ((1, 2), (2, 0), (0, 1)):
            zero &= np.asarray(w1[i] * w2[j] - w1[j] * w2[i] == 0, dtype=bool)
        out[undecided] = zero
    return out
