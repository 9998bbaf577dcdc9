"""SR-LS by its secular equation, as Beck, Stoica & Li write it (IEEE TSP 56(5), 2008).

With y = (x, ‖x‖²), A = [−2aᵢᵀ 1], b = rᵢ² − ‖aᵢ‖², D = diag(1, 1, 1, 0) and
f = (0, 0, 0, −½): min ‖Ay − b‖² subject to yᵀDy + 2fᵀy = 0, solved by
y(λ) = (AᵀA + λD)⁻¹(Aᵀb − λf) at the root of φ(λ) = yᵀDy + 2fᵀy on
I = (−1/λ₁, ∞), λ₁ the largest eigenvalue of (AᵀA)^-½ D (AᵀA)^-½, where φ is
strictly decreasing (their Theorem 3.2); the root by bisection, as they suggest.
In the user's coordinates, uncentred, as written: the point is to measure that.
With the eigen-decomposition K = (AᵀA)^-½ D (AᵀA)^-½ = UΛUᵀ and W = (AᵀA)^-½ U,
y(λ) = W z with z = (g − λh)/(1 + λΛ), g = WᵀAᵀb, h = Wᵀf, and
φ(λ) = Σ Λⱼzⱼ² + 2hⱼzⱼ: every bisection step is elementwise.
"""

from __future__ import annotations

import numpy as np

from roundoff.core import portable
from roundoff.core.contract import FloatArray
from roundoff.core.status import Status
from roundoff.multi._common import COPLANAR, DEGENERATE, centred, sanitized, shape_flags
from roundoff.multi.registry import MultiMethod, MultiOutput, register

#: Bisection steps: enough to close any float64 bracket.
STEPS = 200


def _product(P: FloatArray, Q: FloatArray) -> FloatArray:
    """Batched matrix products (N, i, k)(N or 1, k, j), each entry a left-to-right sum."""
    return portable.total(P[:, :, :, None] * Q[..., None, :, :], axis=2)


def solve_srls(stations: FloatArray, ranges: FloatArray, objective: str) -> MultiOutput:
    """Beck, Stoica & Li's SR-LS: bisection on the secular equation.

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
    ranges : ndarray, shape (N, n)
    objective : str
        "squared" (the only one).

    Returns
    -------
    MultiOutput
        DEGENERATE_STATIONS where AᵀA is singular at n·u as computed (coplanar or
        collinear stations make A rank-deficient; so does a far offset, uncentred),
        with COPLANAR_STATIONS where the stations are; NOT_CONVERGED where no sign
        change of φ was found (the hard case).
    """
    N, n, _ = stations.shape
    dt = stations.dtype
    A = np.concatenate([-2 * stations, np.ones((N, n, 1), dtype=dt)], axis=2)
    b = ranges * ranges - (stations * stations).sum(axis=2)
    # Gram matrices entry by entry, each a left-to-right sum (no BLAS: machine-independent).
    AtA: FloatArray = portable.total(A[:, :, :, None] * A[:, :, None, :], axis=1)
    Atb = portable.total(A * b[:, :, None], axis=1)
    with np.errstate(all="ignore"):
        AtA, bad = sanitized(AtA)
        ev, V = portable.symmetric_eigen(AtA)
        singular = (ev[:, 0] <= n * np.finfo(dt).eps * ev[:, 3]) | bad
        ev = np.where(singular[:, None], 1, ev)
        inv_sqrt = _product(V * (1 / np.sqrt(ev))[:, None, :], np.swapaxes(V, 1, 2))
        D = np.diag(np.array([1, 1, 1, 0], dtype=dt))
        lam_k, U = portable.symmetric_eigen(sanitized(_product(_product(inv_sqrt, D), inv_sqrt))[0])
        W = _product(inv_sqrt, U)
        g = portable.total(W * Atb[:, :, None], axis=1)
        h = W[:, 3, :] * dt.type(-0.5)
        lo = -1 / lam_k[:, 3]
        hi = np.abs(lo) + 1

        def phi(lam: FloatArray) -> FloatArray:
            z = (g - lam[:, None] * h) / (1 + lam[:, None] * lam_k)
            return (lam_k * z * z + 2 * h * z).sum(axis=1)

        for _ in range(60):  # widen until φ(hi) < 0
            grow = phi(hi) >= 0
            if not grow.any():
                break
            hi = np.where(grow, hi * 4, hi)
        for _ in range(STEPS):
            mid = lo + (hi - lo) / 2
            pos = phi(mid) > 0
            lo, hi = np.where(pos, mid, lo), np.where(pos, hi, mid)
        lam = hi
        z = (g - lam[:, None] * h) / (1 + lam[:, None] * lam_k)
        x = portable.matvec(W, z)[:, :3]
    unsolved = ~(phi(lo) >= 0) & ~singular  # no sign change inside I: the hard case
    coplanar = shape_flags(centred(stations)[1])[0]
    status = np.where(singular, DEGENERATE, 0) | np.where(coplanar, COPLANAR, 0)
    status |= np.where(unsolved, int(Status.NOT_CONVERGED), 0)
    x[singular] = np.nan
    return MultiOutput(x, x.copy(), status.astype(np.uint8))


register(
    MultiMethod(
        "srls",
        solve_srls,
        "SR-LS by bisection on its secular equation, uncentred (Beck, Stoica & Li)",
        ("squared",),
    )
)
