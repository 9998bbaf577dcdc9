"""Range least squares in a flat, curved valley: Newton about the stations' line.

Stations that lie nearly on a line make Σ(‖x − aᵢ‖ − rᵢ)² nearly invariant under
rotation about that line: its minimizers sit at the bottom of a ring-shaped valley
whose curvature along the ring is tiny (λ_min/λ_max down to 1e-12 at a thickness of
1e-9). Newton's method in Cartesian coordinates crawls along such a valley — each step
that follows the tangent leaves the ring and is refused — and a float64 start is too
far from the minimizer for the integer certification (:func:`range_ls.refine`, plain
Newton) to converge.

In cylindrical coordinates about the line the valley is straight: x = c + s·e₁ +
ρ(cos θ·e₂ + sin θ·e₃). A damped Newton iteration in (s, ρ, θ), in fixed-point integers
at prec + 128 bits (:mod:`roundoff.truth.cylinder`), takes the start to within
2^-(prec+8) of the stationary point in a few dozen steps; the integer Cartesian Newton
then certifies it (or not) exactly as any other candidate. The coordinates are only a
parametrization — any axis near the stations' line makes the valley nearly straight —
so the axis is taken from floats (the principal direction of the stations, one-sided
Jacobi) and made orthonormal in mpmath.

No floats decide anything here beyond the choice of coordinates; no I/O.
"""

from __future__ import annotations

from typing import Any

import mpmath
import numpy as np
import numpy.typing as npt

from roundoff.core import portable
from roundoff.truth import range_ls
from roundoff.truth.cylinder import WORK_BITS, fixed, minimize

#: Distinct ring-search points per case taken on to the fixed-point Newton and the
#: certification.
POLISHED = 3

#: Float64 damped-Newton steps of the ring search (it only brings starts close).
FLOAT_STEPS = 80
#: Copies of each start turned about the line (the ring is searched from all of them).
TURNS = 8


def ring_search(
    stations: npt.NDArray[np.float64],
    ranges: npt.NDArray[np.float64],
    starts: npt.NDArray[Any],
    weights: npt.NDArray[np.float64] | None = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Damped Newton in cylindrical coordinates about each case's station line, in
    float64, vectorised, from each start and its copies turned by 2πk/TURNS about the
    line (a flat ring can hold its minimum anywhere around it).

    Parameters
    ----------
    stations : ndarray, shape (M, n, 3)
    ranges : ndarray, shape (M, n)
    starts : ndarray, shape (M, 3)
    weights : ndarray, shape (M, n), optional
        Station weights of the objective (default all 1).

    Returns
    -------
    points : ndarray, shape (M, TURNS, 3)
        Where each copy stopped (NaN where it broke down): starts for :func:`minimize`.
    values : ndarray, shape (M, TURNS)
        The objective there (inf where it broke down).
    """
    st = np.asarray(stations, dtype=np.float64)
    M, n, _ = st.shape
    c = portable.total(st, axis=1) / n  # elementwise sums: the same bits on every machine
    _, v = portable.singular_values(st - c[:, None, :])
    e1 = v[:, :, 0]
    p = np.asarray(starts, dtype=np.float64) - c
    s0 = portable.dot(p, e1)
    radial = p - s0[:, None] * e1
    rho0 = portable.norm(radial)
    with np.errstate(all="ignore"):
        e2 = radial / rho0[:, None]
        e3 = np.stack(
            [
                e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1],
                e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2],
                e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0],
            ],
            axis=1,
        )
    rep = np.repeat(np.arange(M), TURNS)
    turn = np.tile(np.arange(TURNS) * (2 * np.pi / TURNS), M)
    q = np.stack([s0[rep], rho0[rep], turn], axis=1)
    frame = (c[rep], e1[rep], e2[rep], e3[rep])
    a, r = st[rep], np.asarray(ranges, dtype=np.float64)[rep]
    wt = None if weights is None else np.asarray(weights, dtype=np.float64)[rep]
    lam = np.full(q.shape[0], 1e-3)
    with np.errstate(all="ignore"):
        f, g, H, x = _float_terms(q, frame, a, r, wt)
        for _ in range(FLOAT_STEPS):
            diag = np.abs(np.stack([H[:, 0, 0], H[:, 1, 1], H[:, 2, 2]], axis=1)).max(axis=1)
            step = portable.solve(H + (lam * diag)[:, None, None] * np.eye(3), g)
            qn = q - step
            fn, gn, Hn, xn = _float_terms(qn, frame, a, r, wt)
            better = fn <= f
            q = np.where(better[:, None], qn, q)
            f = np.where(better, fn, f)
            g = np.where(better[:, None], gn, g)
            H = np.where(better[:, None, None], Hn, H)
            x = np.where(better[:, None], xn, x)
            lam = np.clip(np.where(better, lam * 0.1, lam * 10.0), 1e-15, 1e15)
    bad = ~np.isfinite(x).all(axis=1) | ~np.isfinite(f)
    x[bad] = np.nan
    f = np.where(bad, np.inf, f)
    return x.reshape(M, TURNS, 3), f.reshape(M, TURNS)


def _float_terms(
    q: npt.NDArray[np.float64],
    frame: tuple[npt.NDArray[np.float64], ...],
    a: npt.NDArray[np.float64],
    r: npt.NDArray[np.float64],
    wt: npt.NDArray[np.float64] | None = None,
) -> tuple[npt.NDArray[np.float64], ...]:
    """:func:`_terms` over a batch in float64 (elementwise: the same bits everywhere),
    the station weights wt applied where given (each factor 1 exact otherwise)."""
    c, e1, e2, e3 = frame
    sn, cs = portable.sin_cos(q[:, 2])
    b = cs[:, None] * e2 + sn[:, None] * e3
    t = -sn[:, None] * e2 + cs[:, None] * e3
    x = c + q[:, 0:1] * e1 + q[:, 1:2] * b
    d = x[:, None, :] - a
    dist = portable.norm(d, axis=2)
    res = dist - r
    u = d / dist[..., None]
    one = np.ones_like(r) if wt is None else wt
    w = one * r / dist
    f = portable.total(one * res * res, axis=1)
    g = 2 * portable.total((one * res)[..., None] * u, axis=1)
    outer = (w[..., None, None] * u[..., :, None]) * u[..., None, :]
    H = 2 * (
        portable.total(one - w, axis=1)[:, None, None] * np.eye(3) + portable.total(outer, axis=1)
    )
    J = np.stack([e1, b, q[:, 1:2] * t], axis=2)  # (M, 3 coordinates, 3 parameters)
    gq = np.stack([portable.dot(g, J[:, :, k]) for k in range(3)], axis=1)
    HJ = np.stack([portable.matvec(H, J[:, :, k]) for k in range(3)], axis=2)
    Hq = np.stack(
        [
            np.stack([portable.dot(J[:, :, k], HJ[:, :, m]) for m in range(3)], axis=1)
            for k in range(3)
        ],
        axis=1,
    )
    gt = portable.dot(g, t)
    Hq[:, 1, 2] += gt
    Hq[:, 2, 1] += gt
    Hq[:, 2, 2] -= q[:, 1] * portable.dot(g, b)
    return f, gq, Hq, x


def to_fixed(value: Any, k: int, frac: int) -> int:
    """An mpmath number as a fixed-point integer in a case's unit 2^k (⌊value·2^(frac−k)⌋).

    Parameters
    ----------
    value : mpmath.mpf
    k, frac : int

    Returns
    -------
    int
    """
    return fixed(value, frac - k)


def certify(
    stations: npt.NDArray[Any],
    ranges: npt.NDArray[Any],
    cases: list[tuple[Any, ...]],
    failed: dict[int, list[Any]],
    best: list[tuple[list[int], int] | None],
    prec: int,
    frac: int,
    weights: list[list[int] | None] | None = None,
) -> None:
    """The float points Cartesian Newton could not certify, where nothing was certified
    or where such a point lies lower than the certified minimum: a flat valley about a
    nearly straight station set, where Newton in Cartesian coordinates crawls. Newton
    about the stations' line (roundoff.truth.valley) — a float64 ring search from each
    of them turned about the line, then the fixed-point Newton — brings the best
    distinct points close enough to certify. Fills ``best`` in place.

    Parameters
    ----------
    stations, ranges : ndarray, shape (M, n, 3) and (M, n)
        The batch's cases, float64 (exact values of the data).
    cases : list of (A, R, k)
        Each case as integers in its unit 2^k.
    failed : dict of int to list of ndarray
        Per case, the float points (3,) Cartesian Newton could not certify.
    best : list of (point, objective) or None
        Per case, the certified minimum so far (point at scale 2^frac, objective at
        scale 2^(2·frac)); replaced where a lower one is certified.
    prec, frac : int
        The truth's precision and fractional bits.
    weights : list of (list of int or None), optional
        Each case's integer weights of the objective (None: all 1).
    """
    ws = weights or [None] * len(cases)

    def lower(j: int) -> bool:
        held = best[j]
        if held is None:
            return True
        k = cases[j][2]
        top = float(mpmath.ldexp(mpmath.mpf(held[1]), 2 * k - 2 * frac))
        W = ws[j]
        wt = None if W is None else np.array([float(w) for w in W])
        return any(_objective(stations[j], ranges[j], p, wt) < top for p in failed[j])

    todo = [j for j in sorted(failed) if lower(j)]
    owners = [j for j in todo for _ in failed[j]]
    if not owners:
        return
    fw = range_ls.float_weights([ws[j] for j in owners], ranges.shape[1])
    pts, vals = ring_search(
        stations[owners], ranges[owners], np.array([p for j in todo for p in failed[j]]), fw
    )
    rows_of: dict[int, list[int]] = {}
    for i, o in enumerate(owners):
        rows_of.setdefault(o, []).append(i)
    for j in todo:
        rows = rows_of[j]
        found = polish(
            stations[j], ranges[j], cases[j], pts[rows], vals[rows], prec, frac, 0, ws[j]
        )
        for got in found:
            held = best[j]
            if held is None or got[1] < held[1]:
                best[j] = got


def polish(
    stations: npt.NDArray[Any],
    ranges: npt.NDArray[Any],
    case: tuple[Any, ...],
    points: npt.NDArray[Any],
    values: npt.NDArray[Any],
    prec: int,
    frac: int,
    limit: int = 0,
    weights: list[int] | None = None,
) -> list[tuple[list[int], int]]:
    """The ring search's lowest ``limit`` (default POLISHED) distinct points of one case,
    each taken to the stationary point by :func:`minimize` and certified by the integer
    Newton.

    Parameters
    ----------
    stations, ranges : ndarray, shape (n, 3) and (n,)
        float64, exact values of the data.
    case : (A, R, k)
        The case as integers in its unit 2^k.
    points, values : ndarray, shape (..., 3) and (...)
        :func:`ring_search`'s points and objectives for this case.
    prec, frac : int
    limit : int
        Points taken on at most (0: POLISHED).
    weights : list of int, optional
        The case's integer weights of the objective (default all 1).

    Returns
    -------
    list of (point, objective)
        The certified minima (scale 2^frac; objective at 2^(2·frac)).
    """
    # The certification runs WORK_BITS wider (Newton's own rounding there is amplified
    # by 1/λ_min); the certified point and objective come back to 2^frac.
    wide = frac + WORK_BITS
    extra = wide - frac
    cand = np.asarray(points).reshape(-1, 3)
    order = np.argsort(np.asarray(values).ravel(), kind="stable")
    A, R, k = case
    size = float(np.ptp(stations, axis=0).max())
    tried: list[Any] = []
    out = []
    for i in order:
        p = cand[i]
        if not np.isfinite(p).all() or len(tried) >= (limit or POLISHED):
            continue
        if any(np.abs(p - t).max() <= 1e-6 * size for t in tried):
            continue
        tried.append(p)
        x = minimize(stations, ranges, p, prec, weights)
        if x is None:
            continue
        X = [to_fixed(v, k, wide) for v in x]
        certified = range_ls.refine(X, A, R, wide, prec, weights)
        if certified is not None:
            out.append(([c >> extra for c in certified[0]], certified[1] >> (2 * extra)))
    return out


def _objective(
    st: npt.NDArray[Any], rg: npt.NDArray[Any], p: npt.NDArray[Any], wt: Any = None
) -> float:
    """Σ wᵢ(‖p − aᵢ‖ − rᵢ)² in float64 (only to rank candidates; nothing is decided by
    it)."""
    res = portable.norm(np.asarray(st, dtype=np.float64) - p, axis=1) - rg
    return float(portable.total(res * res if wt is None else wt * res * res))
