"""Exact 3×3 integer matrix helpers of the squared-range truth (no I/O; floats only read
exactly, as integers times a power of two)."""

from __future__ import annotations

from typing import Any

Vec = list[int]
Mat = list[list[int]]


def matvec(S: Mat, v: Vec) -> Vec:
    """S·v.

    Parameters
    ----------
    S : list of 3 lists of 3 ints
    v : list of 3 ints

    Returns
    -------
    list of 3 ints
    """
    return [S[i][0] * v[0] + S[i][1] * v[1] + S[i][2] * v[2] for i in range(3)]


def adj(S: Mat) -> Mat:
    """The adjugate: adj S · S = det S · I.

    Parameters
    ----------
    S : list of 3 lists of 3 ints

    Returns
    -------
    list of 3 lists of 3 ints
    """
    a, b, c = S[0]
    d, e, f = S[1]
    g, h, i = S[2]
    return [
        [e * i - f * h, c * h - b * i, b * f - c * e],
        [f * g - d * i, a * i - c * g, c * d - a * f],
        [d * h - e * g, b * g - a * h, a * e - b * d],
    ]


def det(S: Mat) -> int:
    """The determinant.

    Parameters
    ----------
    S : list of 3 lists of 3 ints

    Returns
    -------
    int
    """
    a = adj(S)
    return S[0][0] * a[0][0] + S[0][1] * a[1][0] + S[0][2] * a[2][0]


def minors2(S: Mat) -> int:
    """The sum of the principal 2×2 minors (the μ coefficient of det(S + μI)).

    Parameters
    ----------
    S : list of 3 lists of 3 ints

    Returns
    -------
    int
    """
    return (
        S[0][0] * S[1][1]
        - S[0][1] * S[1][0]
        + S[0][0] * S[2][2]
        - S[0][2] * S[2][0]
        + S[1][1] * S[2][2]
        - S[1][2] * S[2][1]
    )


def positive_definite(S: Mat, m: int, e: int) -> bool:
    """Whether S + (m / 2^e)·I is positive definite (Sylvester's criterion, exact).

    Parameters
    ----------
    S : list of 3 lists of 3 ints
        Symmetric.
    m, e : int
        The shift m / 2^e.

    Returns
    -------
    bool
    """
    M = [[(S[i][j] << e) + (m if i == j else 0) for j in range(3)] for i in range(3)]
    return M[0][0] > 0 and M[0][0] * M[1][1] - M[0][1] ** 2 > 0 and det(M) > 0


def cross(a: Vec, b: Vec) -> Vec:
    """a × b.

    Parameters
    ----------
    a, b : list of 3 ints

    Returns
    -------
    list of 3 ints
    """
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def exact_shape(stations: Any) -> tuple[Any, Any]:
    """Whether each case's stations are exactly coplanar, and exactly collinear.

    The squared-range truth's own test (:func:`roundoff.truth.squared.squared_case`):
    with the stations as exact integers (one power of two per case) and S the scatter of
    n·aᵢ − Σa, coplanar iff det S = 0 and collinear iff its 2×2 principal minors sum to 0
    (S is positive semidefinite, so that sum is 0 only at rank ≤ 1).

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
        Finite float32 or float64.

    Returns
    -------
    coplanar, collinear : ndarray of bool, shape (N,)
    """
    import numpy as np

    from roundoff.truth.dyadic import scaled_integers

    st = np.asarray(stations)
    N, n = st.shape[0], st.shape[1]
    coplanar = np.zeros(N, dtype=bool)
    collinear = np.zeros(N, dtype=bool)
    if N == 0:
        return coplanar, collinear
    ints, _ = scaled_integers(st.reshape(N, n * 3))
    for c in range(N):
        A = [[int(ints[c, 3 * i + k]) for k in range(3)] for i in range(n)]
        C = [sum(a[k] for a in A) for k in range(3)]
        S = [[0] * 3 for _ in range(3)]
        for a in A:
            d = [n * a[k] - C[k] for k in range(3)]
            for i in range(3):
                for j in range(3):
                    S[i][j] += d[i] * d[j]
        collinear[c] = minors2(S) == 0
        coplanar[c] = det(S) == 0
    return coplanar, collinear


def plane_normal(A: list[Vec]) -> Vec:
    """The stations' plane normal that fixes which mirror branch is ``upper``.

    Parameters
    ----------
    A : list of integer 3-vectors
        The stations.

    Returns
    -------
    list of 3 ints
        ν = (aᵢ − a₁) × (aⱼ − a₁) for the first i with aᵢ ≠ a₁ and the first j > i
        that makes it non-zero (0 if all stations are collinear).
    """
    for i in range(1, len(A)):
        d1 = [A[i][c] - A[0][c] for c in range(3)]
        if not any(d1):
            continue
        for a in A[i + 1 :]:
            nu = cross(d1, [a[c] - A[0][c] for c in range(3)])
            if any(nu):
                return nu
        return [0, 0, 0]
    return [0, 0, 0]
