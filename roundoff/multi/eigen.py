"""Squared-range least squares as an eigenvalue problem (after Larsson et al. 2025).

In coordinates centred on the stations' centroid (ãᵢ), with S = Σ ãᵢãᵢᵀ,
bᵢ = rᵢ² − ‖ãᵢ‖², v = Σ bᵢãᵢ and B = Σ bᵢ, the SR-LS minimizer is
x̃ = −(S + μI)⁻¹ v / 2 with ‖x̃‖² = (B + 2μ)/n, μ > −σ_min(S) (Beck, Stoica & Li,
IEEE TSP 56(5), 2008). Writing α = (S + μI)⁻¹ v/2·s, β = (S + μI)⁻¹ α and keeping
the constraint's linear form, (α, β, s) is an eigenvector of the 7×7 matrix

    [ −S   0      v/2 ]
    [  I  −S      0   ]
    [  0  n vᵀ/4  −B/2 ]

for the eigenvalue μ; the minimizer's μ is its largest real eigenvalue (Larsson,
Larsson, Åström & Oskarsson, "Single-Source Localization as an Eigenvalue
Problem", arXiv 2502.18135, prove the analogous statement for their matrix; the
matrix above is our own derivation of one with that property). μ is then polished
by two Newton steps on the secular equation and x̃ = −(S + μI)⁻¹v/2 evaluated in S's
eigenbasis. Coplanar stations are the hard case: where μ = 0 the two
mirror minimizers x_p ± t·ν̂ are returned, as the exact truth does.
"""

from __future__ import annotations

from typing import Any

import numpy as np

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


def secular_terms(a: FloatArray, ranges: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The secular equation's data: S = Σ ãᵢãᵢᵀ, v = Σ bᵢãᵢ, B = Σ bᵢ.

    Parameters
    ----------
    a : ndarray, shape (N, n, 3)
        Stations centred on their centroid.
    ranges : ndarray, shape (N, n)

    Returns
    -------
    S, v, B : ndarray, shapes (N, 3, 3), (N, 3), (N,)
    """
    b = ranges * ranges - (a * a).sum(axis=2)
    S = np.einsum("nki,nkj->nij", a, a)
    v = np.einsum("nk,nki->ni", b, a)
    return S, v, b.sum(axis=1)


def largest_real_eigenvalue(S: FloatArray, v: FloatArray, B: FloatArray, n: int) -> FloatArray:
    """μ of the SR-LS minimizer: the largest real eigenvalue of the 7×7 matrix (module doc).

    Parameters
    ----------
    S : ndarray, shape (N, 3, 3)
    v : ndarray, shape (N, 3)
    B : ndarray, shape (N,)
    n : int
        Number of stations.

    Returns
    -------
    ndarray, shape (N,)
        In the dtype of S (NaN where no eigenvalue is real).
    """
    N = S.shape[0]
    M = np.zeros((N, 7, 7), dtype=S.dtype)
    M[:, :3, :3] = -S
    M[:, 3:6, 3:6] = -S
    M[:, 3:6, :3] = np.eye(3, dtype=S.dtype)
    M[:, :3, 6] = v / 2
    M[:, 6, 3:6] = v * (n / 4)
    M[:, 6, 6] = -B / 2
    M, bad = sanitized(M)
    with np.errstate(all="ignore"):
        w = np.linalg.eigvals(M)
        w[bad] = np.nan
        scale = np.abs(w).max(axis=1, keepdims=True)
        real = np.abs(w.imag) <= np.sqrt(np.finfo(S.dtype).eps) * scale
    return np.where(real, w.real, -np.inf).max(axis=1).astype(S.dtype)


#: Newton steps on the secular equation after the eigenvalue.
POLISH_STEPS = 2


def polish(
    mu: FloatArray, sig: FloatArray, w: FloatArray, B: FloatArray, n: int, where: Any
) -> FloatArray:
    """Newton steps on φ(μ) = Σ wⱼ² / (4(σⱼ + μ)²) − (B + 2μ)/n from the eigenvalue.

    The eigenvalue of the non-symmetric 7×7 matrix comes with an error of about
    u·‖M‖; two Newton steps on the secular equation in S's eigenbasis (σ, w = Qᵀv)
    bring μ to the rounding of its inputs (measured: p99 e_u on m_uwb_room, n = 6,
    float64, 9.6e3 without, 57 with). A step that would leave (−σ_min, ∞) is not taken.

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
        phi = (w * w / (4 * den * den)).sum(axis=1) - (B + 2 * mu) / n
        dphi = -(w * w / (2 * den * den * den)).sum(axis=1) - mu.dtype.type(2 / n)
        new = mu - phi / dphi
        ok = where & np.isfinite(new) & (new > -sig[:, 0])
        mu = np.where(ok, new, mu)
    return mu


def solve_eigen(stations: FloatArray, ranges: FloatArray, objective: str) -> MultiOutput:
    """The SR-LS global minimizer from the largest real eigenvalue.

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
    ranges : ndarray, shape (N, n)
    objective : str
        "squared" (the only one).

    Returns
    -------
    MultiOutput
        COPLANAR_STATIONS with both mirror minimizers where the stations are coplanar,
        DEGENERATE_STATIONS where they are collinear.
    """
    n = stations.shape[1]
    c, a = centred(stations)
    S, v, B = secular_terms(a, ranges)
    mu = largest_real_eigenvalue(S, v, B, n)
    coplanar, collinear, normal = shape_flags(a)
    with np.errstate(all="ignore"):
        sig, vec = np.linalg.eigh(sanitized(S)[0])
        w = np.einsum("nji,nj->ni", vec, v)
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
        x = -np.einsum("nij,nj->ni", vec, comp)
        upper, lower = x.copy(), x.copy()
        # The hard case: μ* = 0 when the stations are coplanar and the plane's own
        # minimizer is not enough; the out-of-plane offset t solves ‖x‖² = B/n.
        coef = np.where(np.arange(3) == 0, 0, -w / (2 * sig))
        xp = np.einsum("nij,nj->ni", vec, coef)
        t2 = B / n - (xp * xp).sum(axis=1)
        hard = coplanar & (t2 >= 0)
        t = np.sqrt(np.where(hard, t2, 0))[:, None]
        up_h, lo_h = orient(xp + t * vec[:, :, 0], xp - t * vec[:, :, 0], stations, normal)
    upper = np.where(hard[:, None], up_h, upper) + c
    lower = np.where(hard[:, None], lo_h, lower) + c
    status = np.where(coplanar, COPLANAR, 0) | np.where(collinear, DEGENERATE, 0)
    # P has odd degree, so a real eigenvalue always exists; one the imaginary-part test
    # rejected (or a non-finite μ) must not pass as the centroid: no answer, said so.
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
        "SR-LS from the largest real eigenvalue of a 7×7 matrix, centred (Larsson et al.)",
        ("squared",),
        lapack=True,
    )
)
