"""The linearized solvers: subtract one sphere's equation from the others.

‖x − aᵢ‖² − rᵢ² = 0 minus the same for a reference sphere is linear in x:
2(aᵢ − a_ref)·x = ‖aᵢ‖² − ‖a_ref‖² − rᵢ² + r_ref². ``linear`` takes the first
station as reference and writes the system in the user's coordinates, as it is
usually written; ``linear_centred`` subtracts the mean equation in coordinates
centred on the stations' centroid (the same solution as SR-LS with ‖x‖² left
free). Both are solved in least squares by the SVD (what ``numpy.linalg.lstsq``
does; here one-sided Jacobi, which rounds alike on every machine), with the rank
decided at n·u.
"""

from __future__ import annotations

import numpy as np

from roundoff.core import portable
from roundoff.core.contract import FloatArray
from roundoff.multi._common import COPLANAR, DEGENERATE, centred
from roundoff.multi.registry import MultiMethod, MultiOutput, register


def _lstsq(A: FloatArray, b: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Least-squares solutions of a batch (N, m, 3) x = (N, m) and rank-deficient rows."""
    if A.shape[1] < 3:
        # Fewer equations than unknowns (three stations, one sphere subtracted).
        return np.full((A.shape[0], 3), np.nan, dtype=A.dtype), np.ones(A.shape[0], bool)
    tol = max(A.shape[1], 3) * float(np.finfo(A.dtype).eps)
    x, deficient = portable.lstsq(A, b, tol)
    return x, deficient


def _finish(x: FloatArray, deficient: np.ndarray) -> MultiOutput:
    status = np.where(deficient, DEGENERATE | COPLANAR, 0).astype(np.uint8)
    x[deficient] = np.nan
    return MultiOutput(x, x.copy(), status)


def solve_linear(stations: FloatArray, ranges: FloatArray, objective: str) -> MultiOutput:
    """Linearized least squares, first sphere subtracted, user coordinates.

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
    ranges : ndarray, shape (N, n)
    objective : str
        "linear" (the only one).

    Returns
    -------
    MultiOutput
        DEGENERATE_STATIONS|COPLANAR_STATIONS where the system is rank-deficient.
    """
    a0, r0 = stations[:, :1, :], ranges[:, :1]
    A = 2 * (stations[:, 1:, :] - a0)
    sq = (stations * stations).sum(axis=2)
    b = sq[:, 1:] - sq[:, :1] - ranges[:, 1:] * ranges[:, 1:] + r0 * r0
    return _finish(*_lstsq(A, b))


def solve_linear_centred(stations: FloatArray, ranges: FloatArray, objective: str) -> MultiOutput:
    """Linearized least squares, mean sphere subtracted, centred coordinates.

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
    ranges : ndarray, shape (N, n)
    objective : str
        "linear_centred" (the only one).

    Returns
    -------
    MultiOutput
        DEGENERATE_STATIONS|COPLANAR_STATIONS where the system is rank-deficient.
    """
    c, a = centred(stations)
    b = ranges * ranges - (a * a).sum(axis=2)
    x, deficient = _lstsq(-2 * a, b - b.mean(axis=1, keepdims=True))
    return _finish(x + c, deficient)


register(
    MultiMethod(
        "linear",
        solve_linear,
        "linearized least squares, first sphere subtracted, as usually written",
        ("linear",),
    )
)
register(
    MultiMethod(
        "linear_centred",
        solve_linear_centred,
        "linearized least squares on centred coordinates, mean sphere subtracted",
        ("linear_centred",),
    )
)
