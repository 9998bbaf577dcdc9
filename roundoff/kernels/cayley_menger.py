"""Cayley–Menger determinants by cofactor (Laplace) expansion, written out.

The bordered matrices of squared distances (docs/math.md#notation-and-the-cayley-menger-quantities)
have literal 0 and 1 entries; the expansions below skip a term whose entry is the literal 0 and omit
a multiplication by the literal 1, and otherwise expand along the first row exactly as a textbook
would. Entries are arrays of one dtype (or those two Python literals), so the evaluation stays in
that dtype.

Normalisation (Thomas & Ros 2005, Section II):
D(p1..pn; q1..qn) = 2 (-1/2)^n det(bordered matrix).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.floating[Any]]
Entry = Any  # an array, or the Python literal 0 or 1
Matrix = Sequence[Sequence[Entry]]


def _is_literal(x: Entry, value: int) -> bool:
    return isinstance(x, int) and x == value


def _times(coef: Entry, minor: Entry) -> Entry:
    if _is_literal(coef, 1):
        return minor
    return coef * minor


def _expand(row: Sequence[Entry], minors: Sequence[Any]) -> Entry:
    """Sum of (-1)^j row[j] minor_j over the non-zero entries, left to right."""
    total: Entry = None
    for j, coef in enumerate(row):
        if _is_literal(coef, 0):
            continue
        term = _times(coef, minors[j]())
        if total is None:
            total = term if j % 2 == 0 else -term
        else:
            total = total + term if j % 2 == 0 else total - term
    return 0 if total is None else total


def _minor(m: Matrix, col: int) -> list[list[Entry]]:
    return [[x for j, x in enumerate(row) if j != col] for row in m[1:]]


def det2(m: Matrix) -> Entry:
    """Determinant of a 2×2 matrix: m00 m11 - m01 m10.

    Parameters
    ----------
    m : 2×2 nested list of arrays or numbers

    Returns
    -------
    array or number
        The determinant, in the entries' type.
    """
    return _expand(m[0], [lambda: m[1][1], lambda: m[1][0]])


def det3(m: Matrix) -> Entry:
    """Determinant of a 3×3 matrix by expansion along its first row.

    Parameters
    ----------
    m : 3×3 nested list of arrays or numbers

    Returns
    -------
    array or number
        The determinant, in the entries' type.
    """
    return _expand(m[0], [lambda j=j: det2(_minor(m, j)) for j in range(3)])


def det4(m: Matrix) -> Entry:
    """Determinant of a 4×4 matrix by expansion along its first row (3×3 minors).

    Parameters
    ----------
    m : 4×4 nested list of arrays or numbers

    Returns
    -------
    array or number
        The determinant, in the entries' type.
    """
    return _expand(m[0], [lambda j=j: det3(_minor(m, j)) for j in range(4)])


def det5(m: Matrix) -> Entry:
    """Determinant of a 5×5 matrix by expansion along its first row (4×4 minors).

    Parameters
    ----------
    m : 5×5 nested list of arrays or numbers

    Returns
    -------
    array or number
        The determinant, in the entries' type.
    """
    return _expand(m[0], [lambda j=j: det4(_minor(m, j)) for j in range(5)])


def bordered(s: Matrix) -> list[list[Entry]]:
    """The Cayley–Menger bordered matrix [[0, 1, …], [1, s]] of a block.

    Parameters
    ----------
    s : k×k nested list of arrays or numbers
        The block of squared distances.

    Returns
    -------
    list of list
        The (k+1)×(k+1) bordered matrix.
    """
    k = len(s)
    return [[0] + [1] * k] + [[1, *row] for row in s]


def cm_triangle(s12: FloatArray, s13: FloatArray, s23: FloatArray) -> FloatArray:
    """D(p1, p2, p3) = 4 A² = -1/4 det of the bordered 4×4 matrix.

    Parameters
    ----------
    s12, s13, s23 : ndarray
        Squared edge lengths, one float dtype.

    Returns
    -------
    ndarray
        D3 by cofactor expansion, in that dtype.
    """
    m = bordered([[0, s12, s13], [s12, 0, s23], [s13, s23, 0]])
    return det4(m) * -0.25


def cm_tetrahedron(
    s12: FloatArray,
    s13: FloatArray,
    s14: FloatArray,
    s23: FloatArray,
    s24: FloatArray,
    s34: FloatArray,
) -> FloatArray:
    """D(p1, p2, p3, p4) = 36 V² = 1/8 det of the bordered 5×5 matrix.

    Parameters
    ----------
    s12, s13, s14, s23, s24, s34 : ndarray
        Squared distances |p_i - p_j|², one float dtype, any broadcastable shape.

    Returns
    -------
    ndarray
        D4 by cofactor expansion, in that dtype.
    """
    m = bordered(
        [
            [0, s12, s13, s14],
            [s12, 0, s23, s24],
            [s13, s23, 0, s34],
            [s14, s24, s34, 0],
        ]
    )
    return det5(m) * 0.125


def cm_B2(
    s12: FloatArray,
    s13: FloatArray,
    s14: FloatArray,
    s23: FloatArray,
    s24: FloatArray,
    s34: FloatArray,
) -> FloatArray:
    """B2 = D(p1, p2, p3; p1, p2, p4) = -1/4 det of the bordered bideterminant matrix.

    Parameters
    ----------
    s12, s13, s14, s23, s24, s34 : ndarray
        Squared distances |p_i - p_j|², one float dtype, any broadcastable shape.

    Returns
    -------
    ndarray
        B2 by cofactor expansion, in that dtype.
    """
    m = bordered([[0, s12, s14], [s12, 0, s24], [s13, s23, s34]])
    return det4(m) * -0.25


def cm_B1(
    s12: FloatArray,
    s13: FloatArray,
    s14: FloatArray,
    s23: FloatArray,
    s24: FloatArray,
    s34: FloatArray,
) -> FloatArray:
    """B1 = D(p1, p2, p3; p1, p3, p4) = -1/4 det of the bordered bideterminant matrix.

    Parameters
    ----------
    s12, s13, s14, s23, s24, s34 : ndarray
        Squared distances |p_i - p_j|², one float dtype, any broadcastable shape.

    Returns
    -------
    ndarray
        B1 by cofactor expansion, in that dtype.
    """
    m = bordered([[0, s13, s14], [s12, s23, s24], [s13, 0, s34]])
    return det4(m) * -0.25
