"""``numpy_det``: formula (12) with ``numpy.linalg.det``'s algorithm on the bordered matrices.

What a user gets by typing the Cayley–Menger determinants into numpy (baseline):
LU with partial pivoting, then numpy's assembly of the determinant (sign · exp of
the sum of log |u_ii|), in the array's dtype (float32 stays float32). The LU is
:func:`roundoff.core.portable.det`, LAPACK's unblocked order written out
elementwise: ``numpy.linalg.det`` itself runs through the machine's BLAS kernels,
which round differently from one processor to the next, and a measurement of it
would not be the same on every machine (docs/reproducibility.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.core import portable
from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.methods._common import assemble_formula12, cross, squared_distances
from roundoff.methods.registry import register, register_tracer


def _bordered(blocks: list[list[FloatArray | int]], n: int, dt: np.dtype[Any]) -> FloatArray:
    k = len(blocks)
    m = np.ones((n, k + 1, k + 1), dtype=dt)
    m[:, 0, 0] = 0
    for i, row in enumerate(blocks):
        for j, x in enumerate(row):
            m[:, i + 1, j + 1] = x
    return m


def _determinants(
    stations: FloatArray, ranges: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, dict[str, FloatArray]]:
    """p1, v1, v2 and D3, D4, B1, B2 by numpy.linalg.det's algorithm on the bordered
    matrices."""
    p1, v1, v2, (s12, s13, s14, s23, s24, s34) = squared_distances(stations, ranges)
    n, dt = s12.shape[0], s12.dtype
    det = portable.det  # looked up here: the operation counter replaces it
    D3 = det(_bordered([[0, s12, s13], [s12, 0, s23], [s13, s23, 0]], n, dt)) * -0.25
    B2 = det(_bordered([[0, s12, s14], [s12, 0, s24], [s13, s23, s34]], n, dt)) * -0.25
    B1 = det(_bordered([[0, s13, s14], [s12, s23, s24], [s13, 0, s34]], n, dt)) * -0.25
    full: list[list[FloatArray | int]] = [
        [0, s12, s13, s14],
        [s12, 0, s23, s24],
        [s13, s23, 0, s34],
        [s14, s24, s34, 0],
    ]
    D4 = det(_bordered(full, n, dt)) * 0.125
    return p1, v1, v2, {"D3": D3, "D4": D4, "B1": B1, "B2": B2}


@register(
    "numpy_det",
    "formula (12), numpy.linalg.det's LU on bordered matrices — baseline",
    faithful=False,
)
def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches of formula (12) with the determinants as ``numpy.linalg.det`` computes
    them (see the module's docstring).

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    MethodOutput
        upper, lower (N, 3) in the compute dtype (branch order:
        docs/math.md#formula-12-and-the-branch-order) and the (N,) flags the evaluation
        decides itself.
    """
    p1, v1, v2, q = _determinants(stations, ranges)
    return assemble_formula12(p1, v1, v2, cross(v1, v2), q["D3"], q["B1"], q["B2"], q["D4"])


@register_tracer("numpy_det")
def trace(stations: FloatArray, ranges: FloatArray) -> dict[str, FloatArray]:
    """D3, D4, B1, B2 as :func:`evaluate` computes them.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    dict of str to ndarray
        The named intermediates, (N,) each, computed by the evaluation's own code.
    """
    return _determinants(stations, ranges)[3]
