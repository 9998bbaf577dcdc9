"""The exact side test: are the range minima on the two sides of the stations' plane
told apart by the data at the given noise?

The statistic (docs/multistation.md#the-side-the-data-cannot-tell): for two candidates
x₁, x₂ with distances dₖᵢ = ‖xₖ − aᵢ‖ and residuals eₖᵢ = dₖᵢ − rᵢ, δᵢ = d₂ᵢ − d₁ᵢ,

    q = |Σ δᵢ(e₁ᵢ + e₂ᵢ)/σᵢ²| / (2‖δ/σ‖),

the difference of the two χ² in standard deviations of that difference under Gaussian
range noise (to first order its mean is ±‖δ/σ‖², its standard deviation 2‖δ/σ‖). The
side is identifiable where q ≥ :data:`SIDE_Z`. Here x₁ is the certified global
candidate and x₂ the lowest certified minimum on the other side of the stations'
least-squares plane (among every start the truth tried, else from x₁'s mirror image,
through the flat-valley route where Cartesian Newton cannot be certified:
:func:`mirror_minima`), both exact binary rationals; q is evaluated in mpmath at 2·prec
bits, far beyond what decides a comparison with SIDE_Z away from ties.
"""

from __future__ import annotations

from typing import Any

import mpmath
import numpy as np
import numpy.typing as npt

from roundoff.core import portable
from roundoff.truth import range_ls, valley
from roundoff.truth.intmat import plane_normal

#: The side test's threshold, in standard deviations of the χ² difference: a side
#: chosen where q ≥ SIDE_Z is the wrong one with probability at most Φ(−3) = 0.13%
#: (to first order). roundoff.multi.side applies the same test to the solvers.
SIDE_Z = 3.0

Vec = list[int]


def statistic(
    X: Vec, Y: Vec, A: list[Vec], R: list[int], k: int, frac: int, sigma: Any, prec: int
) -> Any:
    """q of the module docstring for two points of one case, in mpmath.

    Parameters
    ----------
    X, Y : list of 3 ints
        The candidates at scale 2^frac in the case's unit 2^k.
    A, R : the case's stations and ranges as integers (unit 2^k)
    k, frac : int
    sigma : sequence of float, length n
        σᵢ in length units, > 0.
    prec : int
        Working bits (2·prec are used).

    Returns
    -------
    mpmath.mpf
        q ≥ 0; 0 where δ = 0.
    """
    with mpmath.workprec(2 * prec):
        one = mpmath.ldexp(1, -frac)
        chi2, spread = mpmath.mpf(0), mpmath.mpf(0)
        for a, r, s in zip(A, R, sigma, strict=True):
            d1 = mpmath.sqrt(sum((X[j] - (a[j] << frac)) ** 2 for j in range(3))) * one
            d2 = mpmath.sqrt(sum((Y[j] - (a[j] << frac)) ** 2 for j in range(3))) * one
            w = mpmath.ldexp(1, k) / mpmath.mpf(float(s))  # 1/σᵢ in the case's unit
            delta = d2 - d1
            chi2 += delta * w * w * ((d1 - r) + (d2 - r))
            spread += (delta * w) ** 2
        if spread == 0:
            return mpmath.mpf(0)
        return abs(chi2) / (2 * mpmath.sqrt(spread))


def _plane(stations: npt.NDArray[Any]) -> tuple[npt.NDArray[Any], npt.NDArray[Any]]:
    """The centroid and least-squares plane normal of stations (n, 3), or of each case of a
    batch (M, n, 3) at once (float64, portable: a case's bits do not depend on its batch)."""
    st = np.asarray(stations, dtype=np.float64)
    one = st.ndim == 2
    st = st[None] if one else st
    c = st.mean(axis=1)
    _, v = portable.singular_values(st - c[:, None, :])
    return (c[0], v[0, :, 2]) if one else (c, v[:, :, 2])


def _height(X: Vec, scale: float, c: npt.NDArray[Any], normal: npt.NDArray[Any]) -> float:
    """Signed distance of X·scale from the plane through c with unit normal ``normal``."""
    return float(portable.dot(np.array([float(v) * scale for v in X]) - c, normal))


def _mirror(X: Vec, scale: float, c: npt.NDArray[Any], normal: npt.NDArray[Any]) -> Any:
    """X·scale reflected in that plane, in floats."""
    p = np.array([float(v) * scale for v in X])
    return p - 2.0 * float(portable.dot(p - c, normal)) * normal


#: Far-side ring points polished and certified per case in a flat valley (the lowest
#: first; each is an mpmath Newton at prec + 128 bits, ~15 ms).
FAR_POLISHED = 1


def _beyond(
    plane: tuple[Any, Any], scale: float, best: tuple[Vec, int], found: list[Any]
) -> list[Any]:
    """The points of ``found`` beyond the plane (centroid, normal) from ``best``'s (each
    a (point, objective); ``scale`` takes a point to the stations' length unit)."""
    h0 = _height(best[0], scale, *plane)
    return [g for g in found if _height(g[0], scale, *plane) * h0 < 0]


def mirror_minima(
    stations: npt.NDArray[Any],
    ranges: npt.NDArray[Any],
    cases: list[tuple[Any, ...]],
    best: list[tuple[Vec, int] | None],
    certified: list[list[tuple[Vec, int]]],
    sigma: npt.NDArray[Any] | None,
    coplanar: list[bool],
    prec: int,
    frac: int,
    weights: list[list[int] | None] | None = None,
) -> tuple[dict[int, list[tuple[Vec, int]]], dict[int, tuple[Any, Any]]]:
    """:func:`side_pair`'s last resort for every case the side test runs on, a batch at
    once (case by case the float runs were a quarter of the multi-station sweep's time):
    the certified minima reached from each minimizer's mirror image in the stations'
    plane. Float Newton's end point, certified; where that cannot be certified (a flat
    valley about a nearly straight station set, where Cartesian Newton crawls), the
    valley's ring search about the line from the image, and its points on the far side
    polished and certified (:func:`valley.polish`).

    Parameters
    ----------
    stations, ranges : ndarray, shape (M, n, 3) and (M, n)
    cases : list of (A, R, k)
    best : list of (point, objective) or None
        Each case's certified minimizer (scale 2^frac).
    certified : list of list of (point, objective)
        Each case's certified minima so far: a case with one beyond the plane from its
        minimizer needs no search.
    sigma : ndarray, shape (M, n), optional
        None: no side test, nothing to run.
    coplanar : list of bool
        Cases of exactly coplanar stations (their pair is the mirror pair; no test).
    prec, frac : int
    weights : list of (list of int or None), optional
        Each case's integer weights of the objective (None: all 1).

    Returns
    -------
    minima : dict of int to list of (point, objective)
        Per case run; not yet sorted by side (the caller keeps those beyond the plane).
    planes : dict of int to (centroid, normal)
        The stations' least-squares plane of every case the side test runs on (computed
        here for the batch; :func:`side_pair` takes it rather than computing it again).
    """
    if sigma is None:
        return {}, {}
    todo = [
        (j, b)
        for j, b in enumerate(best)
        if b is not None and not coplanar[j] and (np.asarray(sigma[j]) > 0).all()
    ]
    if not todo:
        return {}, {}
    # Each case's plane once, for the batch (it decides the sides below and in side_pair).
    cs, normals = _plane(stations[[j for j, _ in todo]])
    planes = {j: (c, nv) for (j, _), c, nv in zip(todo, cs, normals, strict=True)}

    def scale(j: int) -> float:
        return 2.0 ** (cases[j][2] - frac)

    have = [(j, b) for j, b in todo if not _beyond(planes[j], scale(j), b, certified[j])]
    if not have:
        return {}, planes
    idx = [j for j, _ in have]
    starts = np.array([_mirror(b[0], scale(j), *planes[j]) for j, b in have])
    ws = weights or [None] * len(cases)
    fw = range_ls.float_weights([ws[j] for j in idx], ranges.shape[1])
    reached = range_ls.float_newton(stations[idx], ranges[idx], starts, fw)
    out: dict[int, list[tuple[Vec, int]]] = {}
    flat = []
    for i, (j, p) in enumerate(zip(idx, reached, strict=True)):
        A, R, k = cases[j]
        got = None
        if np.isfinite(p).all():
            got = range_ls.refine(
                [range_ls.to_fixed(float(v), k, frac) for v in p], A, R, frac, prec, ws[j]
            )
        if got is not None:
            out[j] = [got]
        else:
            flat.append(i)
    if flat:
        rows = [idx[i] for i in flat]
        pts, vals = valley.ring_search(stations[rows], ranges[rows], starts[flat], fw[flat])
        for j, P, V, s0 in zip(rows, pts, vals, starts[flat], strict=True):
            c, normal = planes[j]
            # Only the ring's points beyond the plane, where the image started.
            far = np.sign(portable.dot(P - c, normal)) == np.sign(portable.dot(s0 - c, normal))
            P = np.where(far[:, None], P, np.nan)
            out[j] = valley.polish(
                stations[j], ranges[j], cases[j], P, V, prec, frac, FAR_POLISHED, ws[j]
            )
    return out, planes


def side_pair(
    stations: npt.NDArray[Any],
    ranges: npt.NDArray[Any],
    case: tuple[Any, ...],
    best: tuple[Vec, int],
    certified: list[tuple[Vec, int]],
    sigma: npt.NDArray[Any],
    prec: int,
    frac: int,
    mirror: list[tuple[Vec, int]] | None = None,
    plane: tuple[Any, Any] | None = None,
    weights: list[int] | None = None,
) -> tuple[Vec, Vec] | None:
    """Both candidates where the side test fails, else None.

    Parameters
    ----------
    stations, ranges : ndarray, shape (n, 3) and (n,)
        The case, float64 (exact values of the data).
    case : (A, R, k)
        The case as integers in its unit 2^k.
    best : (point, objective)
        The certified minimizer (scale 2^frac; objective at 2^(2·frac)).
    certified : list of (point, objective)
        Every certified minimum found for the case (``best`` among them or not).
    sigma : ndarray, shape (n,)
        σᵢ in length units; some σᵢ ≤ 0: None (noise-free data always tell).
    prec, frac : int
        The truth's precision and fractional bits.
    mirror : list of (point, objective), optional
        The certified minima reached from the minimizer's mirror image
        (:func:`mirror_minima`, a batch at once); found here if not given and needed.
    plane : (centroid, normal), optional
        The stations' least-squares plane (:func:`mirror_minima` computes it for the
        batch); computed here if not given.
    weights : list of int, optional
        The case's integer weights of the objective (None: all 1).

    Returns
    -------
    (upper, lower) or None
        Upper on the side ν = plane_normal(A) points to, as for COPLANAR_STATIONS.
    """
    A, R, k = case
    if (np.asarray(sigma) <= 0).any():
        return None
    plane, scale = _plane(stations) if plane is None else plane, 2.0 ** (k - frac)
    others = _beyond(plane, scale, best, certified)
    if not others:
        if mirror is None:
            one = [False]
            found, _ = mirror_minima(
                stations[None], ranges[None], [case], [best], [[]], sigma[None], one, prec, frac,
                [weights],
            )  # fmt: skip
            mirror = found.get(0, [])
        others = _beyond(plane, scale, best, mirror)
    if not others:
        return None
    Y = min(others, key=lambda g: g[1])[0]
    X = best[0]
    if statistic(X, Y, A, R, k, frac, sigma, prec) >= SIDE_Z:
        return None
    nu = plane_normal(A)
    side = sum((X[i] - Y[i]) * nu[i] for i in range(3))
    return (X, Y) if side >= 0 else (Y, X)
