"""``manolakis``: the matrix form (13) — constants from the stations, then one
mat-vec and one quadratic form per range triple (docs/methods.md#manolakis-matrix-form).

With s = (r1², r2², r3²):  p4 = A s + b ± sqrt(sᵀ Q s + gᵀ s + c) n̂, where
A = V G⁻¹ E, b = p1 + V G⁻¹ e0, Q = -Eᵀ G⁻¹ E, g = (1, 0, 0) - 2 Eᵀ G⁻¹ e0,
c = -e0ᵀ G⁻¹ e0, n̂ = (v1 × v2)/|v1 × v2|, G the Gram matrix of (v1, v2) and
G⁻¹ = adj(G)/det G (D. E. Manolakis, "Efficient solution and performance
analysis of 3-D position estimation by trilateration", IEEE Trans. AES 32(4),
1996; Thomas & Ros 2005, eq. 13).

For tracking, :func:`roundoff.api.precompute` keeps these constants for a station
triple and solves every new range triple with them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.core.status import Status, new_status
from roundoff.methods._common import cross, dot, nonfinite, split
from roundoff.methods.registry import register

NAME = "manolakis"


def constants(stations: FloatArray) -> dict[str, Any]:
    """Manolakis' constants in component-major form, written out entry by entry.

    With G⁻¹ = [[a, c], [c, d]] = adj(G)/det G, M = V G⁻¹ = [M0 M1],
    E = ½ [[1, -1, 0], [1, 0, -1]] and e0 = ½ (s12, s13).

    Parameters
    ----------
    stations : ndarray, shape (M, 3, 3)
        In the compute dtype.

    Returns
    -------
    dict
        A, Q (nested lists of (M,) entries), b, n_hat (3, M), g (list of (M,)),
        c and det = det G (M,).
    """
    p1, p2, p3, _ = split(stations, stations[:, 0, :])
    v1 = p2 - p1
    v2 = p3 - p1
    s12 = dot(v1, v1)
    s13 = dot(v2, v2)
    gg = dot(v1, v2)
    det = s12 * s13 - gg * gg
    a = s13 / det
    c = -gg / det
    d = s12 / det
    M0 = a * v1 + c * v2
    M1 = c * v1 + d * v2
    # A = M E; b = p1 + M e0.
    A = [[(M0[i] + M1[i]) * 0.5, M0[i] * -0.5, M1[i] * -0.5] for i in range(3)]
    b = p1 + (s12 * M0 + s13 * M1) * 0.5
    # Q = -Eᵀ G⁻¹ E (symmetric).
    Q00 = (a + c * 2 + d) * -0.25
    Q01 = (a + c) * 0.25
    Q02 = (c + d) * 0.25
    Q = [[Q00, Q01, Q02], [Q01, a * -0.25, c * -0.25], [Q02, c * -0.25, d * -0.25]]
    # g = (1, 0, 0) - 2 Eᵀ G⁻¹ e0 and c = -e0ᵀ G⁻¹ e0, with t = 2 G⁻¹ e0.
    t0 = a * s12 + c * s13
    t1 = c * s12 + d * s13
    g = [1 - (t0 + t1) * 0.5, t0 * 0.5, t1 * 0.5]
    c0 = (s12 * t0 + s13 * t1) * -0.25
    n = cross(v1, v2)
    n_hat = n / np.sqrt(dot(n, n))
    return {"A": A, "b": b, "Q": Q, "g": g, "c": c0, "n_hat": n_hat, "det": det}


def stack(k: dict[str, Any]) -> tuple[FloatArray, ...]:
    """The constants as arrays, case-major.

    Parameters
    ----------
    k : dict
        As :func:`constants` returns them.

    Returns
    -------
    tuple of ndarray
        A (M, 3, 3), b (M, 3), Q (M, 3, 3), g (M, 3), c (M,), n_hat (M, 3).
    """
    A = np.stack([np.stack(row) for row in k["A"]]).transpose(2, 0, 1)
    Q = np.stack([np.stack(row) for row in k["Q"]]).transpose(2, 0, 1)
    return A, k["b"].T, Q, np.stack(k["g"]).T, k["c"], k["n_hat"].T


def station_status(k: dict[str, Any], prior: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """Flags the stations alone decide, given the constants.

    Parameters
    ----------
    k : dict
        As :func:`constants` returns them.
    prior : ndarray of uint8, shape (M,)
        Input flags; they take precedence.

    Returns
    -------
    ndarray of uint8, shape (M,)
        DEGENERATE_STATIONS where det G is finite and not positive, OVERFLOW where a
        constant is not finite.
    """
    det = k["det"]
    status = new_status(det.shape)
    flat = [x for row in k["A"] + k["Q"] for x in row] + list(k["g"])
    # A finite, non-positive det G means degenerate stations; anything else that is
    # not finite (det G = inf or NaN from inf - inf included) is an overflow.
    degenerate = np.isfinite(det) & ~(det > 0)
    overflow = nonfinite(det, k["b"], k["c"], k["n_hat"], *flat) & ~degenerate
    status[overflow] |= int(Status.OVERFLOW)
    status[degenerate] |= int(Status.DEGENERATE_STATIONS)
    return np.where(prior != 0, prior, status).astype(status.dtype)


def finish_solve(
    ps: FloatArray, lift: FloatArray, h2: FloatArray, station_status: npt.NDArray[np.uint8]
) -> MethodOutput:
    # Cases whose stations already failed keep that status alone.
    """Both branches and their flags from p = A s + b, the lift and h².

    Parameters
    ----------
    ps : ndarray, shape (N, 3)
        A s + b.
    lift : ndarray, shape (N, 3)
        sqrt(max(h², 0)) n̂.
    h2 : ndarray, shape (N,)
        sᵀ Q s + gᵀ s + c.
    station_status : ndarray of uint8, shape (N,)
        The stations' flags; a case whose stations failed keeps them alone.

    Returns
    -------
    MethodOutput
        NO_REAL_SOLUTION where h² < 0, OVERFLOW where anything is not finite.
    """
    status = station_status.copy()
    fine = status == 0
    status[fine & (h2 < 0)] |= int(Status.NO_REAL_SOLUTION)
    status[fine & ~(np.isfinite(h2) & np.isfinite(ps).all(axis=1))] |= int(Status.OVERFLOW)
    return MethodOutput(ps + lift, ps - lift, status)


@register(
    NAME,
    "Manolakis' matrix form (13): precomputed constants, mat-vec + quadratic form",
    degree=4,
    compiled=True,
)
def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches by Manolakis' matrix form (13), constants and all per case.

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
    k = constants(stations)
    status = station_status(k, new_status((stations.shape[0],)))
    r = ranges.T.copy()
    s = r * r
    A, Q, g = k["A"], k["Q"], k["g"]
    # p = A s + b ± sqrt(sᵀ Q s + gᵀ s + c) n̂, entry by entry.
    ps = np.stack([A[i][0] * s[0] + A[i][1] * s[1] + A[i][2] * s[2] + k["b"][i] for i in range(3)])
    Qs = [Q[i][0] * s[0] + Q[i][1] * s[1] + Q[i][2] * s[2] for i in range(3)]
    h2 = (
        (s[0] * Qs[0] + s[1] * Qs[1] + s[2] * Qs[2])
        + (g[0] * s[0] + g[1] * s[1] + g[2] * s[2])
        + k["c"]
    )
    lift = np.sqrt(np.maximum(h2, 0)) * k["n_hat"]
    return finish_solve(ps.T, lift.T, h2, status)
