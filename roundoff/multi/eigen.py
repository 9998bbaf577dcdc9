"""Squared-range least squares through the eigenbasis of S and its secular equation.

In coordinates centred on the stations' centroid (ãᵢ), with S = Σ ãᵢãᵢᵀ,
bᵢ = rᵢ² − ‖ãᵢ‖², v = Σ bᵢãᵢ and B = Σ bᵢ, the SR-LS minimizer is
x̃ = −(S + μI)⁻¹ v / 2 with ‖x̃‖² = (B + 2μ)/n, μ > −σ_min(S) (Beck, Stoica & Li,
IEEE TSP 56(5), 2008). In S's eigenbasis (S = QΣQᵀ, w = Qᵀv) that constraint is the
secular equation φ(μ) = Σ wⱼ²/(4(σⱼ + μ)²) − (B + 2μ)/n = 0, whose left side is
convex and strictly decreasing on (−σ_min, ∞): its one root there is found by Newton's
method from the left (which cannot overshoot a convex decreasing function), with
bisection where the left end sits on the pole. Larsson, Larsson, Åström & Oskarsson
("Single-Source Localization as an Eigenvalue Problem", arXiv 2502.18135) obtain μ as
the largest real eigenvalue of a 7×7 matrix instead; this module did so until LAPACK's
non-symmetric eigensolver was found to round by the machine's BLAS kernel (the report
must not depend on the machine), and the Newton polish it needed already made μ a
function of the secular equation alone. S's eigenbasis comes from cyclic Jacobi
(:func:`roundoff.core.portable.symmetric_eigen`). Coplanar stations are the hard
case: where μ = 0 the two mirror minimizers x_p ± t·ν̂ are returned, as the exact
truth does.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.core import portable
from roundoff.core.contract import FloatArray
from roundoff.core.status import Status
from roundoff.multi._common import (
    COPLANAR,
    DEGENERATE,
    centred,
    orient,
    sanitized,
    shape_flags,
)
from roundoff.multi.registry import MultiMethod, MultiOutput, register


def secular_terms(
    a: FloatArray, ranges: FloatArray, weights: FloatArray | None = None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The secular equation's data: S = Σ wᵢãᵢãᵢᵀ, v = Σ wᵢbᵢãᵢ, B = Σ wᵢbᵢ.

    Parameters
    ----------
    a : ndarray, shape (N, n, 3)
        Stations centred on their (weighted) centroid.
    ranges : ndarray, shape (N, n)
    weights : ndarray, shape (N, n), optional
        Station weights (default all 1).

    Returns
    -------
    S, v, B : ndarray, shapes (N, 3, 3), (N, 3), (N,)
    """
    b = ranges * ranges - (a * a).sum(axis=2)
    if weights is None:
        S = portable.total(a[:, :, :, None] * a[:, :, None, :], axis=1)
        v = portable.total(b[:, :, None] * a, axis=1)
        return S, v, b.sum(axis=1)
    wa = weights[:, :, None] * a
    S = portable.total(wa[:, :, :, None] * a[:, :, None, :], axis=1)
    v = portable.total((weights * b)[:, :, None] * a, axis=1)
    return S, v, portable.total(weights * b, axis=1)


def weighted_centred(
    stations: FloatArray, weights: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The weighted centroid c = Σwᵢaᵢ / Σwᵢ (N, 3), the stations relative to it and Σwᵢ.

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
    weights : ndarray, shape (N, n)

    Returns
    -------
    c, a, total : ndarray, shapes (N, 3), (N, n, 3), (N,)
    """
    total = portable.total(weights, axis=1)
    c = portable.total(weights[:, :, None] * stations, axis=1) / total[:, None]
    return c, stations - c[:, None, :], total


#: Newton (or bisection) steps on the secular equation at most; each from the left end of
#: the bracket, so the iterate only moves right and converges quadratically.
ROOT_STEPS = 100


def secular_root(sig: FloatArray, w: FloatArray, B: FloatArray, n: int) -> FloatArray:
    """μ of the SR-LS minimizer: the root of φ on (−σ_min, ∞) (module doc).

    Parameters
    ----------
    sig : ndarray, shape (N, 3)
        Eigenvalues of S, ascending.
    w : ndarray, shape (N, 3)
        v in S's eigenbasis.
    B : ndarray, shape (N,)
    n : int
        Number of stations.

    Returns
    -------
    ndarray, shape (N,)
        In the dtype of sig; −σ_min where φ has no root right of the pole (w₀ = 0 and
        φ(−σ_min) ≤ 0: Beck's hard case), NaN where the data are not finite.
    """
    f = sig.dtype.type
    nn = f(n)

    def phi(mu: FloatArray) -> tuple[FloatArray, FloatArray]:
        den = sig + mu[:, None]
        # (w/(2·den))², not w²/(4·den²): w is of the stations' size cubed, its square
        # would overflow where the point's coordinates do not.
        h = w / (f(2) * den)
        q = h * h
        return q.sum(axis=1) - (B + f(2) * mu) / nn, -(f(2) * q / den).sum(axis=1) - f(2) / nn

    with np.errstate(all="ignore"):
        lo = -sig[:, 0]
        # An upper end with φ < 0: the step, of μ's size (the stations' size squared),
        # grows fourfold until φ changes sign.
        step = np.abs(sig).max(axis=1) + np.abs(B) / nn
        step = np.where(step > 0, step, f(1))
        hi = lo + step
        for _ in range(64):
            grow = ~(phi(hi)[0] < 0) & np.isfinite(hi)
            if not grow.any():
                break
            step = np.where(grow, step * f(4), step)
            hi = np.where(grow, lo + step, hi)
        val, slope = phi(lo)
        active = np.isfinite(lo) & np.isfinite(hi)
        for _ in range(ROOT_STEPS):
            if not active.any():
                break
            newton = lo - val / slope
            usable = np.isfinite(val) & (val > 0) & (newton > lo) & (newton < hi)
            t = np.where(usable, newton, lo + (hi - lo) / f(2))
            moved = (t > lo) & (t < hi)
            tv, ts = phi(t)
            right = tv > 0
            take = active & moved & right
            lo, val = np.where(take, t, lo), np.where(take, tv, val)
            slope = np.where(take, ts, slope)
            hi = np.where(active & moved & ~right, t, hi)
            # Done once the bracket admits no point strictly inside it.
            active &= moved
    bad = ~np.isfinite(sig).all(axis=1) | ~np.isfinite(w).all(axis=1) | ~np.isfinite(B)
    return np.where(bad, f(np.nan), lo)


#: Newton steps on the secular equation after the root-finder (from either side).
POLISH_STEPS = 2


def polish(
    mu: FloatArray, sig: FloatArray, w: FloatArray, B: FloatArray, n: int, where: Any
) -> FloatArray:
    """Newton steps on φ(μ) = Σ wⱼ² / (4(σⱼ + μ)²) − (B + 2μ)/n from a root estimate.

    (They brought the 7×7 eigenvalue this module once used, whose error is about
    u·‖M‖, to the rounding of its inputs: p99 e_u on m_uwb_room, n = 6, float64, 9.6e3
    without, 57 with.) After :func:`secular_root` they change μ by a few ulps at most.
    A step that would leave (−σ_min, ∞) is not taken.

    Parameters
    ----------
    mu : ndarray, shape (N,)
    sig : ndarray, shape (N, 3)
        Eigenvalues of S, ascending.
    w : ndarray, shape (N, 3)
        v in S's eigenbasis.
    B : ndarray, shape (N,)
    n : int
        Number of stations.
    where : ndarray of bool, shape (N,)
        Rows to refine (not the coplanar ones: their μ may sit on −σ_min = 0).

    Returns
    -------
    ndarray, shape (N,)
    """
    for _ in range(POLISH_STEPS):
        den = sig + mu[:, None]
        h = w / (2 * den)  # squared after the division, as in secular_root
        phi = (h * h).sum(axis=1) - (B + 2 * mu) / n
        dphi = -(2 * h * h / den).sum(axis=1) - mu.dtype.type(2 / n)
        new = mu - phi / dphi
        ok = where & np.isfinite(new) & (new > -sig[:, 0])
        mu = np.where(ok, new, mu)
    return mu


def solve_eigen(
    stations: FloatArray, ranges: FloatArray, objective: str, weights: FloatArray | None = None
) -> MultiOutput:
    """The SR-LS global minimizer from the root of its secular equation.

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
    ranges : ndarray, shape (N, n)
    objective : str
        "squared" (the only one).
    weights : ndarray, shape (N, n), optional
        Σwᵢ(‖x − aᵢ‖² − rᵢ²)²: about the weighted centroid it has the unweighted form
        with S, v, B weighted and n → Σwᵢ (:mod:`roundoff.truth.squared`).

    Returns
    -------
    MultiOutput
        COPLANAR_STATIONS with both mirror minimizers where the stations are coplanar,
        DEGENERATE_STATIONS where they are collinear.
    """
    n: Any = stations.shape[1]
    # In the compute dtype: float64 weights would promote a float32 solve.
    wt = None if weights is None else np.asarray(weights, dtype=stations.dtype)
    if wt is None:
        c, a = centred(stations)
    else:
        c, a, n = weighted_centred(stations, wt)
    S, v, B = secular_terms(a, ranges, wt)
    coplanar, collinear, normal = shape_flags(a)
    with np.errstate(all="ignore"):
        S_ok, bad = sanitized(S)
        sig, vec = portable.symmetric_eigen(S_ok)
        sig[bad] = np.nan
        w = portable.total(vec * v[:, :, None], axis=1)
        mu = secular_root(sig, w, B, n)
        mu = polish(mu, sig, w, B, n, ~coplanar)
        # x̃ = −(S + μI)⁻¹ v / 2 in S's eigenbasis (where μ was refined).
        comp = w / (2 * (sig + mu[:, None]))
        # Near Beck's hard case (w₀ ≈ 0, μ ≈ −σ₀: symmetric station sets) σ₀ + μ is near
        # its own rounding, and w₀ / (σ₀ + μ) is noise (z = −0.05, or −2e7, for
        # minimizers at z = −1.04, 1.5). The secular equation itself, ‖x̃‖² = (B + 2μ)/n,
        # gives that component's size from the other two, with w₀'s sign. Of the two, the
        # one with the smaller first-order rounding error is taken: u·scale/|σ₀ + μ| for
        # the quotient, u·(|B| + 2|μ|)/(n t²) for the constraint (t² what it leaves for
        # the component) — only where σ₀ + μ is within √u of the eigenvalues' scale
        # (the quotient then has at most half the digits); elsewhere nothing changes.
        rest = (comp[:, 1:] ** 2).sum(axis=1)
        t2 = (B + 2 * mu) / n - rest
        gap = np.abs(sig[:, 0] + mu)
        scale = np.abs(mu) + np.abs(sig).max(axis=1)
        near = ~coplanar & np.isfinite(mu) & (gap <= np.sqrt(np.finfo(sig.dtype).eps) * scale)
        # (the two error estimates, cross-multiplied)
        better = (np.abs(B) + 2 * np.abs(mu)) / n * gap < scale * np.where(t2 > 0, t2, 0)
        c0 = np.where(w[:, 0] < 0, -1, 1) * np.sqrt(np.where(t2 > 0, t2, 0))
        comp[:, 0] = np.where(near & better, c0, comp[:, 0])
        x = -portable.matvec(vec, comp)
        upper, lower = x.copy(), x.copy()
        # The hard case: μ* = 0 when the stations are coplanar and the plane's own
        # minimizer is not enough; the out-of-plane offset t solves ‖x‖² = B/n.
        coef = np.where(np.arange(3) == 0, 0, -w / (2 * sig))
        xp = portable.matvec(vec, coef)
        t2 = B / n - (xp * xp).sum(axis=1)
        hard = coplanar & (t2 >= 0)
        t = np.sqrt(np.where(hard, t2, 0))[:, None]
        up_h, lo_h = orient(xp + t * vec[:, :, 0], xp - t * vec[:, :, 0], stations, normal)
    upper = np.where(hard[:, None], up_h, upper) + c
    lower = np.where(hard[:, None], lo_h, lower) + c
    status = np.where(coplanar, COPLANAR, 0) | np.where(collinear, DEGENERATE, 0)
    # A non-finite μ (non-finite data, or a bracket that overflowed) must not pass as
    # the centroid: no answer, said so.
    lost = ~np.isfinite(mu) & ~hard & ~collinear
    status |= np.where(lost, int(Status.NOT_CONVERGED), 0)
    none = collinear | lost
    upper[none] = np.nan
    lower[none] = np.nan
    return MultiOutput(upper, lower, status.astype(np.uint8))


register(
    MultiMethod(
        "eigen",
        solve_eigen,
        "SR-LS in S's eigenbasis, its secular equation by Newton from the left, centred",
        ("squared",),
        weighted=True,
    )
)
