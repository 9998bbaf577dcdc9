"""Certified local minimizers of range least squares, min Σ(‖x − aᵢ‖ − rᵢ)².

The objective (maximum likelihood under independent Gaussian range noise) has no
closed form, so this truth is **local**: Newton's method in fixed-point integer
arithmetic (``frac`` fractional bits in the input's integer unit, square roots by
``math.isqrt``) from every start we can enumerate — the exact squared-range
minimizers, their mirror images in the stations' best-fit plane and any the caller
gives (the sweep gives every solver's answers) — each
certified as a minimum (last Newton step below 2^-prec units, Hessian positive
definite by Sylvester's criterion), and the certified one with the smallest
objective kept. A global minimum elsewhere, reached from none of these starts,
would be missed; the tests compare with a multistart search on random cases. Where
these starts cannot be certified in a flat valley (nearly collinear stations),
:mod:`roundoff.truth.valley` brings them close enough first.

Floats serve only to bring a start within float64 accuracy of a minimum (a
vectorised damped Newton over the batch); every decision is made in integers.
"""

from __future__ import annotations

import math
from math import isqrt
from typing import Any

import mpmath
import numpy as np
import numpy.typing as npt

from roundoff.core import portable
from roundoff.truth import intmat

Vec = list[int]

#: Newton iterations in integers after the float stage (53 → 106 → 212 → 424 bits).
INT_STEPS = 4
#: Float64 damped-Newton iterations at most (the float stage only brings starts close).
FLOAT_STEPS = 60


def float_newton(
    stations: npt.NDArray[np.float64],
    ranges: npt.NDArray[np.float64],
    x0: npt.NDArray[Any],
    weights: npt.NDArray[np.float64] | None = None,
) -> npt.NDArray[np.float64]:
    """Damped Newton on the range objective Σ wᵢ(‖x − aᵢ‖ − rᵢ)², vectorised over a
    batch, in float64.

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
    ranges : ndarray, shape (N, n)
    x0 : ndarray, shape (N, 3)
        Starts.
    weights : ndarray, shape (N, n), optional
        wᵢ > 0 (default all 1).

    Returns
    -------
    ndarray, shape (N, 3)
        Points where the iteration stopped (NaN rows where it broke down); only a
        start for the integer refinement, which certifies or rejects it.
    """
    c = stations.mean(axis=1)
    a_all = stations - c[:, None, :]
    x = np.asarray(x0, dtype=np.float64) - c
    lam_all = np.full(x.shape[0], 1e-3)
    w_all = np.ones(ranges.shape) if weights is None else np.asarray(weights, dtype=np.float64)
    eye = np.eye(3)
    # Only the starts still moving are iterated (a few slow ones need all the steps).
    active = np.arange(x.shape[0])
    with np.errstate(all="ignore"):
        for _ in range(FLOAT_STEPS):
            if not active.size:
                break
            a, r, xa, lam = a_all[active], ranges[active], x[active], lam_all[active]
            wt = w_all[active]
            d = xa[:, None, :] - a
            dist = portable.norm(d, axis=2)
            res = dist - r
            u = d / dist[..., None]
            g = portable.total((wt * res)[..., None] * u, axis=1)
            w = wt * r / dist
            outer = (w[..., None, None] * u[..., :, None]) * u[..., None, :]
            H = portable.total(wt - w, axis=1)[:, None, None] * eye + portable.total(outer, axis=1)
            f0 = portable.total(wt * res * res, axis=1)
            step = -portable.solve(H + lam[:, None, None] * eye, g)
            dn = portable.norm(xa[:, None, :] + step[:, None, :] - a, axis=2)
            f1 = portable.total(wt * (dn - r) * (dn - r), axis=1)
            better = f1 <= f0
            xn = np.where(better[:, None], xa + step, xa)
            x[active] = xn
            lam_all[active] = np.clip(np.where(better, lam * 0.1, lam * 10.0), 1e-12, 1e12)
            # Done once a step is at float64's resolution of x (or breaks down).
            tiny = np.abs(step).max(axis=1) <= 1e-15 * (np.abs(xn).max(axis=1) + 1.0)
            active = active[~(tiny | ~np.isfinite(step).all(axis=1))]
    return x + c


def float_weights(weights: list[list[int] | None], n: int) -> npt.NDArray[np.float64]:
    """Integer weights per case as floats for the float stages (M, n): each case's
    divided by its largest (1 where None); only starting guesses depend on them.

    Parameters
    ----------
    weights : list of (list of int or None)
    n : int

    Returns
    -------
    ndarray, shape (M, n)
    """
    out = np.ones((len(weights), n))
    for j, W in enumerate(weights):
        if W is not None:
            top = max(W)
            out[j] = [float(mpmath.mpf(w) / top) for w in W]
    return out


def to_fixed(value: float, k: int, frac: int) -> int:
    """A float as a fixed-point integer in a case's unit.

    Parameters
    ----------
    value : float
        Finite.
    k : int
        The case's unit is 2^k.
    frac : int
        Fractional bits.

    Returns
    -------
    int
        ⌊value / 2^k · 2^frac⌋.
    """
    m, ex = math.frexp(value)
    mant = int(math.ldexp(m, 53))
    shift = ex - 53 - k + frac
    return mant << shift if shift >= 0 else mant >> -shift


def solve3(H: list[list[int]], g: Vec, frac: int) -> Vec | None:
    """δ with H δ = g at scale 2^frac (H and g at that scale), or None if det H ≤ 0.

    Parameters
    ----------
    H : list of 3 lists of 3 ints
    g : list of 3 ints
    frac : int

    Returns
    -------
    list of 3 ints, or None
    """
    a = intmat.adj(H)
    det = H[0][0] * a[0][0] + H[0][1] * a[1][0] + H[0][2] * a[2][0]
    if det <= 0:
        return None
    return [(v << frac) // det for v in intmat.matvec(a, g)]


def _shifted(A: list[Vec], R: list[int], frac: int) -> list[tuple[int, int, int, int, int]]:
    """Each station and range at scale 2^frac, and the range at scale 2^(2 frac)."""
    return [
        (a[0] << frac, a[1] << frac, a[2] << frac, r << frac, r << (2 * frac))
        for a, r in zip(A, R, strict=True)
    ]


def _newton_terms(
    X: Vec, stations: list[tuple[int, int, int, int, int]], frac: int, W: Vec | None = None
) -> tuple[Vec, list[list[int]], int]:
    """Gradient/2, Hessian/2 (scale 2^frac) and objective (scale 2^(2 frac)) at X, from
    :func:`_shifted` stations, of Σ Wᵢ(‖x − aᵢ‖ − rᵢ)² (positive integer weights,
    default all 1: the same integers as the objective unweighted).

    Written out per coordinate: this loop is most of the range truth's time, and Python
    spends it on indexing, not on the integers (every result is exact, so the order of
    the sums does not matter)."""
    x0, x1, x2 = X
    g0 = g1 = g2 = 0
    h00 = h01 = h02 = h11 = h12 = h22 = 0
    diag = 0
    value = 0
    for (a0, a1, a2, r, r2), wt in zip(stations, W or [1] * len(stations), strict=True):
        d0, d1, d2 = x0 - a0, x1 - a1, x2 - a2
        dd = d0 * d0 + d1 * d1 + d2 * d2
        d = isqrt(dd)
        if d == 0:
            raise ZeroDivisionError
        res = d - r
        value += wt * res * res
        w = wt * (r2 // d)  # wᵢ rᵢ / dᵢ at scale 2^frac
        g0 += (wt * res * d0) // d
        g1 += (wt * res * d1) // d
        g2 += (wt * res * d2) // d
        diag += (wt << frac) - w
        w0, w1 = w * d0, w * d1
        h00 += (w0 * d0) // dd
        h01 += (w0 * d1) // dd
        h02 += (w0 * d2) // dd
        h11 += (w1 * d1) // dd
        h12 += (w1 * d2) // dd
        h22 += (w * d2 * d2) // dd
    return (
        [g0, g1, g2],
        [[h00 + diag, h01, h02], [h01, h11 + diag, h12], [h02, h12, h22 + diag]],
        value,
    )


def refine(
    X: Vec, A: list[Vec], R: list[int], frac: int, prec: int, W: Vec | None = None
) -> tuple[Vec, int] | None:
    """Newton in integers from X; the certified minimizer and its objective, or None.

    Parameters
    ----------
    X : list of 3 ints
        The start at scale 2^frac in the input's integer unit.
    A, R : stations and ranges as integers
    frac : int
        Fractional bits of the iteration.
    prec : int
        The last step must be below 2^-prec units for the point to count as stationary.
    W : list of positive ints, optional
        Per-station weights of the objective Σ Wᵢ(‖x − aᵢ‖ − rᵢ)² (default all 1).

    Returns
    -------
    tuple or None
        (point at scale 2^frac, objective at scale 2^(2·frac)) where the last step is
        small and the Hessian positive definite; None otherwise.
    """
    shifted = _shifted(A, R, frac)
    try:
        for _ in range(INT_STEPS + 8):
            g, H, value = _newton_terms(X, shifted, frac, W)
            step = solve3(H, g, frac)
            if step is None:
                return None
            X = [X[j] - step[j] for j in range(3)]
            if max(abs(s) for s in step) <= 1 << max(frac - prec, 0):
                # The Newton step from here is below 2^-prec units and the Hessian here
                # is positive definite (det > 0 in solve3, and the leading minors):
                # a strict local minimum within that distance.
                pd = H[0][0] > 0 and H[0][0] * H[1][1] - H[0][1] ** 2 > 0
                return (X, value) if pd else None
    except ZeroDivisionError:
        return None
    return None


def mirror(X: Vec, A: list[Vec], nu: Vec, frac: int) -> Vec:
    """A point reflected in the plane through a₁ with normal ν.

    Parameters
    ----------
    X : list of 3 ints
        At scale 2^frac in the input's integer unit.
    A : list of integer 3-vectors
        The stations (a₁ = A[0]).
    nu : list of 3 ints
        The plane's normal.
    frac : int
        Fractional bits of X.

    Returns
    -------
    list of 3 ints
        The mirror image, floor-rounded at scale 2^frac.
    """
    rel = [X[j] - (A[0][j] << frac) for j in range(3)]
    t = rel[0] * nu[0] + rel[1] * nu[1] + rel[2] * nu[2]
    nn = nu[0] ** 2 + nu[1] ** 2 + nu[2] ** 2
    return [X[j] - (2 * t * nu[j]) // nn for j in range(3)]
