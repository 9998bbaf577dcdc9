"""``compensated_newton``: range least squares by damped Newton with double-word residuals
and gradient, compiled, one case at a time (:mod:`roundoff.methods.compiled._range_solve`).

Starts from the linearized least-squares point in the eigenbasis of the stations' scatter
S; where the stations are nearly coplanar (σ₀ ≤ FLAT·σ₂) from both sides of their plane,
the lower minimum kept; where they are nearly collinear (σ₁ ≤ RING·σ₂) in cylindrical
coordinates about their line, from RING_STARTS angles. Exactly coplanar stations give the
mirror pair (COPLANAR_STATIONS), exactly collinear ones no answer (DEGENERATE_STATIONS),
as for every solver; NOT_CONVERGED where no start settled.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from roundoff.core.contract import FloatArray
from roundoff.core.status import Status
from roundoff.multi._common import COPLANAR, DEGENERATE, centred, orient, shape_flags
from roundoff.multi.registry import MultiMethod, MultiOutput, register
from roundoff.truth.intmat import exact_shape


def solve_compensated_newton(
    stations: FloatArray, ranges: FloatArray, objective: str, weights: FloatArray | None = None
) -> MultiOutput:
    """Newton on Σwᵢ(‖x − aᵢ‖ − rᵢ)² with double-word residuals and gradient, compiled.

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
    ranges : ndarray, shape (N, n)
    objective : str
        "range" (the only one).
    weights : ndarray, shape (N, n), optional
        wᵢ > 0 (default all 1: the same bits as unweighted).

    Returns
    -------
    MultiOutput
        COPLANAR_STATIONS with the mirror pair, DEGENERATE_STATIONS (no answer) for
        collinear stations, NOT_CONVERGED (its best point kept) where no start settled.
    """
    from roundoff.methods.compiled._range_solve import solve_batch

    st = np.ascontiguousarray(stations)
    rg = np.ascontiguousarray(ranges)
    N = st.shape[0]
    up = np.empty((N, 3), dtype=st.dtype)
    low = np.empty_like(up)
    code = np.zeros(N, dtype=np.int8)
    iters = np.zeros(N, dtype=np.int32)
    wt = _weights(weights, rg)
    coplanar, collinear = np.zeros(N, dtype=bool), np.zeros(N, dtype=bool)
    normal = np.zeros((N, 3), dtype=st.dtype)
    # Stations certainly spread in three dimensions (4 det S / tr³ S > FLAT), or whose
    # scatter's eigenvalues clear the flags' threshold with room to spare, are neither
    # coplanar nor collinear: the first call solves them and leaves the others (code 3;
    # 2 where not finite), whose shape flags (a one-sided Jacobi, dearer than the solve)
    # the second one takes.
    solve_batch(st, rg, wt, coplanar, collinear, normal, up, low, code, iters, True)
    rest = np.flatnonzero(code >= 2)
    if rest.size:
        sub = st[rest]
        _, a = centred(sub)
        cop, col, nor = shape_flags(a)
        # The rounded centred stations' singular values flag sets merely close to a plane
        # or line (float32: within n·u); the exact test, on those only, keeps the flags
        # where the stations really are, and the nearly planar or collinear routes take
        # the rest.
        flagged = np.flatnonzero((cop | col) & np.isfinite(sub).all(axis=(1, 2)))
        if flagged.size:
            cop[flagged], col[flagged] = exact_shape(sub[flagged])
        coplanar[rest], collinear[rest] = cop, col
        normal[rest] = nor
        u_r, l_r, c_r, i_r = (np.ascontiguousarray(x[rest]) for x in (up, low, code, iters))
        w_rest = wt if wt.shape[0] == 1 else np.ascontiguousarray(wt[rest])
        solve_batch(
            np.ascontiguousarray(sub), np.ascontiguousarray(rg[rest]), w_rest,
            cop, col, np.ascontiguousarray(nor, dtype=st.dtype), u_r, l_r, c_r, i_r,
        )  # fmt: skip
        up[rest], low[rest], code[rest], iters[rest] = u_r, l_r, c_r, i_r
    status = np.where(code == 1, int(Status.NOT_CONVERGED), 0)
    status |= np.where(coplanar, COPLANAR, 0) | np.where(collinear, DEGENERATE, 0)
    if coplanar.any():
        u2, l2 = orient(up, low, st, normal)
        up = np.where(coplanar[:, None], u2, up)
        low = np.where(coplanar[:, None], l2, low)
    return MultiOutput(up, low, status.astype(np.uint8))


def refine(
    stations: FloatArray,
    centred_stations: FloatArray,
    ranges: FloatArray,
    starts: FloatArray,
    max_iter: int,
    weights: FloatArray | None = None,
) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    """The same iteration (double-word; cylindrical about a line) from given starts: the
    side search of every solver (:func:`roundoff.multi.side.resolve_side`'s default).

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
    centred_stations : ndarray, shape (N, n, 3)
        The same, centred and rounded: not used (the kernel centres them exactly itself,
        which rounding them first would spoil).
    ranges : ndarray, shape (N, n)
    starts : ndarray, shape (N, 3)
    max_iter : int
        Iterations at most per case.
    weights : ndarray, shape (N, n), optional
        As for :func:`solve_compensated_newton`.

    Returns
    -------
    x : ndarray, shape (N, 3)
    converged : ndarray of bool, shape (N,)
    """
    from roundoff.methods.compiled._range_solve import refine_batch

    st = np.ascontiguousarray(stations)
    x = np.empty((st.shape[0], 3), dtype=st.dtype)
    ok = np.zeros(st.shape[0], dtype=np.bool_)
    rg = np.ascontiguousarray(ranges)
    refine_batch(st, rg, _weights(weights, rg), np.ascontiguousarray(starts), max_iter, x, ok)
    return x, ok


def _weights(weights: FloatArray | None, ranges: FloatArray) -> FloatArray:
    """The kernels' weights argument: one row of ones where none are given (the kernels
    read row 0 for every case of a one-row array), else in the ranges' dtype, contiguous."""
    if weights is None:
        return np.ones((1, ranges.shape[1]), dtype=ranges.dtype)
    return np.ascontiguousarray(weights, dtype=ranges.dtype)


register(
    MultiMethod(
        "compensated_newton",
        solve_compensated_newton,
        "damped Newton, double-word residuals and gradient, compiled; cylindrical near a line",
        ("range",),
        iterative=True,
        weighted=True,
    )
)


def compile_kernels() -> None:
    """Compile (or load from the cache) the solver's two kernels, float32 and float64."""
    st = np.array([[[0, 0, 0], [4, 0, 0], [0, 4, 0], [0, 0, 4]]], dtype=np.float64)
    rg = np.sqrt(((st - np.array([1.0, 2.0, 3.0])) ** 2).sum(axis=2))
    for dt in (np.float32, np.float64):
        solve_compensated_newton(st.astype(dt), rg.astype(dt), "range")
        refine(st.astype(dt), st.astype(dt), rg.astype(dt), np.zeros((1, 3), dtype=dt), 4)
