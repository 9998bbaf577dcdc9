"""The exact Kalman recursion on a filter's own rounded inputs.

Given what a filter ran on (its F, Q, x₀, P₀ and measurements, each a float of its
compute dtype and so an exact rational), the same recursion is replayed

- in exact rational arithmetic (``Fraction``) for a linear measurement (the loosely
  coupled filter: H = [I 0], the fix z and its covariance R): x⁻ = F x,
  P⁻ = F P Fᵀ + Q, S = P⁻₁₁ + R, K = P⁻ Hᵀ S⁻¹ (S⁻¹ by its adjugate), x = x⁻ + K (z − x⁻₁),
  P = P⁻ − K H P⁻ — every covariance form's recursion in exact arithmetic;
- or in binary floating point of ``prec`` bits (mpmath), also for the EKF, whose
  linearization needs square roots: hᵢ = (p⁻ − aᵢ)ᵀ/ρᵢ, ρᵢ = ‖p⁻ − aᵢ‖, the anchors taken
  one at a time at that one linearization (the batch EKF's update, exactly).

Exact rationals grow with every step (the bits of P roughly double in a few steps),
so they serve short tracks and the cross-check; :func:`replay` runs at ``prec`` and at
2·``prec`` bits and says where the two agree to ``prec`` − 64 bits.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import mpmath
import numpy as np
import numpy.typing as npt

from roundoff.truth.exact import rational_to_float_pair

Mat = list[list[Any]]


#: The bits the sweeps and the report replay at (checked against twice as many).
TRUTH_BITS = 200


def _num(value: float, exact: bool) -> Any:
    return Fraction(value) if exact else mpmath.mpf(value)


def _matrix(a: npt.NDArray[Any], exact: bool) -> Mat:
    return [[_num(float(v), exact) for v in row] for row in np.asarray(a)]


def _mul(A: Mat, B: Mat) -> Mat:
    cols = list(zip(*B, strict=True))
    return [
        [sum((a * b for a, b in zip(row, col, strict=True)), start=0 * row[0]) for col in cols]
        for row in A
    ]


def _vec(A: Mat, x: list[Any]) -> list[Any]:
    return [sum((a * b for a, b in zip(row, x, strict=True)), start=0 * x[0]) for row in A]


def _t(A: Mat) -> Mat:
    return [list(c) for c in zip(*A, strict=True)]


def _inverse3(S: Mat) -> Mat:
    (a, b, c), (d, e, f), (g, h, i) = S
    co = [
        [e * i - f * h, c * h - b * i, b * f - c * e],
        [f * g - d * i, a * i - c * g, c * d - a * f],
        [d * h - e * g, b * g - a * h, a * e - b * d],
    ]
    det = a * co[0][0] + b * co[1][0] + c * co[2][0]
    return [[v / det for v in row] for row in co]


def _predict(x: list[Any], P: Mat, F: Mat, Ft: Mat, Q: Mat) -> tuple[list[Any], Mat]:
    FP = _mul(_mul(F, P), Ft)
    return _vec(F, x), [[FP[i][j] + Q[i][j] for j in range(6)] for i in range(6)]


def _loose_step(x: list[Any], P: Mat, z: list[Any], R: Mat) -> tuple[list[Any], Mat]:
    S = [[P[i][j] + R[i][j] for j in range(3)] for i in range(3)]
    Si = _inverse3(S)
    K = _mul([row[:3] for row in P], Si)  # P Hᵀ S⁻¹, 6 × 3
    nu = [z[i] - x[i] for i in range(3)]
    x = [x[i] + sum((K[i][j] * nu[j] for j in range(3)), start=0 * nu[0]) for i in range(6)]
    HP = P[:3]
    P = [
        [P[i][j] - sum((K[i][k] * HP[k][j] for k in range(3)), start=0 * P[0][0]) for j in range(6)]
        for i in range(6)
    ]
    return x, P


def _ekf_step(
    x: list[Any], P: Mat, anchors: list[list[Any]], z: list[Any], r: Any
) -> tuple[list[Any], Mat]:
    xp = list(x)
    for a, zi in zip(anchors, z, strict=True):
        d = [xp[j] - a[j] for j in range(3)]
        rho = mpmath.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        h = [d[j] / rho for j in range(3)]
        Ph = [sum((P[i][j] * h[j] for j in range(3)), start=0 * rho) for i in range(6)]
        s = sum((h[j] * Ph[j] for j in range(3)), start=0 * rho) + r
        nu = zi - rho - sum((h[j] * (x[j] - xp[j]) for j in range(3)), start=0 * rho)
        K = [v / s for v in Ph]
        x = [x[i] + K[i] * nu for i in range(6)]
        P = [[P[i][j] - K[i] * Ph[j] for j in range(6)] for i in range(6)]
    return x, P


def _cholesky(P: Mat) -> Mat:
    n = len(P)
    L = [[0 * P[0][0] for _ in range(n)] for _ in range(n)]
    for j in range(n):
        L[j][j] = mpmath.sqrt(P[j][j] - sum((L[j][k] ** 2 for k in range(j)), start=0 * P[0][0]))
        for i in range(j + 1, n):
            t = P[i][j] - sum((L[i][k] * L[j][k] for k in range(j)), start=0 * P[0][0])
            L[i][j] = t / L[j][j]
    return L


def _solve(A: Mat, b: list[Any]) -> list[Any]:
    """A x = b by Gaussian elimination (A symmetric positive definite: no pivoting)."""
    n = len(b)
    M = [list(row) + [b[i]] for i, row in enumerate(A)]
    for j in range(n):
        for i in range(j + 1, n):
            f = M[i][j] / M[j][j]
            M[i] = [M[i][k] - f * M[j][k] for k in range(n + 1)]
    x = [0 * b[0]] * n
    for j in range(n - 1, -1, -1):
        x[j] = (M[j][n] - sum((M[j][k] * x[k] for k in range(j + 1, n)), start=0 * b[0])) / M[j][j]
    return x


def _sigma_points(x: list[Any], P: Mat, spread: Any) -> list[list[Any]]:
    """x, then x + spread·(column i of P's Cholesky factor), then the minus ones."""
    n = len(x)
    L = _cholesky(P)
    chi = [list(x)]
    for sign in (1, -1):
        for i in range(n):
            chi.append([x[j] + sign * spread * L[j][i] for j in range(n)])
    return chi


def _ukf_step(
    x: list[Any], P: Mat, anchors: list[list[Any]], z: list[Any], r: Any, w: tuple[Any, ...]
) -> tuple[list[Any], Mat]:
    """The UKF's update at the current precision (the weights and spread as the filter
    rounded them: its recursion's inputs), its sigma points drawn from the prediction."""
    wm, wc, spread = w
    chi = _sigma_points(x, P, spread)
    dX = [[c[j] - x[j] for j in range(len(x))] for c in chi]
    return _ukf_update(chi, x, P, dX, anchors, z, r, wm, wc)


def _unscented_predict_step(
    x: list[Any], P: Mat, F: Mat, Q: Mat, anchors: list[list[Any]], z: list[Any], r: Any,
    w: tuple[Any, ...],
) -> tuple[list[Any], Mat]:  # fmt: skip
    """FilterPy's UKF step: the prediction is the unscented transform of the posterior's
    sigma points through the motion (their weighted mean and spread, plus Q), and the
    update's sigma points are drawn again from it."""
    wm, wc, spread = w
    n, zero = len(x), 0 * x[0]
    chi = [_vec(F, c) for c in _sigma_points(x, P, spread)]
    xm = [sum((wm[i] * chi[i][j] for i in range(len(chi))), start=zero) for j in range(n)]
    dX = [[c[j] - xm[j] for j in range(n)] for c in chi]
    Pm = [
        [sum((wc[i] * dX[i][a] * dX[i][b] for i in range(len(chi))), start=zero) + Q[a][b]
         for b in range(n)]
        for a in range(n)
    ]  # fmt: skip
    return _ukf_step(xm, Pm, anchors, z, r, w)


def _ukf_update(
    chi: list[list[Any]], x: list[Any], P: Mat, dX: list[list[Any]], anchors: list[list[Any]],
    z: list[Any], r: Any, wm: list[Any], wc: list[Any],
) -> tuple[list[Any], Mat]:  # fmt: skip
    """The unscented update of (x, P) from sigma points chi (their deviations dX)."""
    n, nz = len(x), len(z)
    zero = 0 * x[0]
    Z = [
        [mpmath.sqrt(sum(((c[k] - a[k]) ** 2 for k in range(3)), start=zero)) for a in anchors]
        for c in chi
    ]
    zhat = [sum((wm[i] * Z[i][j] for i in range(len(chi))), start=zero) for j in range(nz)]
    dZ = [[Z[i][j] - zhat[j] for j in range(nz)] for i in range(len(chi))]
    Pzz = [
        [
            sum((wc[i] * dZ[i][a] * dZ[i][b] for i in range(len(chi))), start=zero)
            + (r if a == b else zero)
            for b in range(nz)
        ]
        for a in range(nz)
    ]
    Pxz = [
        [sum((wc[i] * dX[i][a] * dZ[i][b] for i in range(len(chi))), start=zero) for b in range(nz)]
        for a in range(n)
    ]
    Kt = [_solve(Pzz, [Pxz[i][b] for b in range(nz)]) for i in range(n)]  # rows of K
    nu = [z[j] - zhat[j] for j in range(nz)]
    x = [x[i] + sum((Kt[i][j] * nu[j] for j in range(nz)), start=zero) for i in range(n)]
    KP = [
        [sum((Kt[i][a] * Pzz[a][b] for a in range(nz)), start=zero) for b in range(nz)]
        for i in range(n)
    ]
    P = [
        [P[i][j] - sum((KP[i][b] * Kt[j][b] for b in range(nz)), start=zero) for j in range(n)]
        for i in range(n)
    ]
    return x, P


def recursion(inputs: Any, track: int, exact: bool = False) -> tuple[list[Any], list[Mat]]:
    """One track's exact (or ``mpmath.mp.prec``-bit) states and covariances, steps 0..T.

    Parameters
    ----------
    inputs : roundoff.tracking.model.TrackInputs
        What the filter ran on.
    track : int
        Which of its tracks.
    exact : bool
        Rational arithmetic (linear measurements only) instead of mpmath's current
        precision.

    Returns
    -------
    states : list of T + 1 lists of 6 numbers
    covariances : list of T + 1 6 × 6 lists
    """
    if exact and inputs.coupling in ("ekf", "ukf"):
        raise ValueError(f"the {inputs.coupling}'s recursion needs square roots: exact=False")
    F, Q = _matrix(inputs.F, exact), _matrix(inputs.Q, exact)
    Ft = _t(F)
    x = [_num(float(v), exact) for v in inputs.x0[track]]
    P = _matrix(inputs.P0[track], exact)
    xs, Ps = [x], [P]
    if inputs.coupling in ("ekf", "ukf"):
        anchors = _matrix(inputs.stations[track], exact)
        r = _num(float(inputs.r), exact)
        T = inputs.ranges.shape[1]
    else:
        T = inputs.z.shape[1]
    unscented = inputs.coupling == "ukf" and inputs.ukf_predict == "unscented"
    for k in range(T):
        if unscented:
            z = [_num(float(v), exact) for v in inputs.ranges[track, k]]
            x, P = _unscented_predict_step(x, P, F, Q, anchors, z, r, _weights(inputs))
        elif inputs.coupling in ("ekf", "ukf"):
            x, P = _predict(x, P, F, Ft, Q)
            z = [_num(float(v), exact) for v in inputs.ranges[track, k]]
            if inputs.coupling == "ekf":
                x, P = _ekf_step(x, P, anchors, z, r)
            else:
                x, P = _ukf_step(x, P, anchors, z, r, _weights(inputs))
        else:
            x, P = _predict(x, P, F, Ft, Q)
        if inputs.coupling not in ("ekf", "ukf") and inputs.used[track, k]:
            z = [_num(float(v), exact) for v in inputs.z[track, k]]
            x, P = _loose_step(x, P, z, _matrix(inputs.R[track, k], exact))
        xs.append(x)
        Ps.append(P)
    return xs, Ps


def _weights(inputs: Any) -> tuple[list[Any], list[Any], Any]:
    """The UKF's weights and spread exactly as the filter's dtype holds them (given with
    the inputs: a filter rounds them once, the recursion replays those values). FilterPy's
    (``ukf_predict`` "unscented") give n + λ instead of its root: it factors (n + λ) P,
    whose exact factor is √(n + λ) times P's."""
    wm, wc, spread = inputs.ukf_weights
    root = mpmath.mpf(float(spread))
    return (
        [mpmath.mpf(float(v)) for v in wm],
        [mpmath.mpf(float(v)) for v in wc],
        mpmath.sqrt(root) if inputs.ukf_predict == "unscented" else root,
    )


def _pairs(values: npt.NDArray[Any]) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Object arrays of mpf/Fraction as float64 (hi, lo) pairs, hi + lo within 2⁻¹⁰⁶."""
    flat = values.ravel()
    hi = np.empty(flat.size)
    lo = np.empty(flat.size)
    for i, v in enumerate(flat):
        if not isinstance(v, Fraction) and not mpmath.isfinite(v):
            # An overflowed input's recursion: no truth there (counted as missing).
            hi[i] = lo[i] = np.nan
            continue
        q = v if isinstance(v, Fraction) else Fraction(*mpmath.mpf(v).as_integer_ratio())
        hi[i], lo[i] = rational_to_float_pair(q.numerator, q.denominator, 0)
    return hi.reshape(values.shape), lo.reshape(values.shape)


def replay(
    inputs: Any, tracks: Any = None, prec: int = 256
) -> tuple[tuple[npt.NDArray[np.float64], ...], npt.NDArray[np.bool_]]:
    """The recursion of ``tracks`` at ``prec`` and 2·``prec`` bits, as float64 pairs.

    Parameters
    ----------
    inputs : roundoff.tracking.model.TrackInputs
    tracks : sequence of int, optional
        Default all.
    prec : int
        Bits (≥ 200 for the claims of u-level errors).

    Returns
    -------
    (x_hi, x_lo, P_hi, P_lo) : tuple of ndarray
        (M, T + 1, 6) and (M, T + 1, 6, 6): the 2·prec-bit values, hi + lo.
    agree : ndarray of bool, shape (M, T + 1)
        Where the two precisions agree to 2^-(prec − 64) of the step's largest entry
        (state and covariance); elsewhere the truth does not answer.
    """
    idx = list(range(inputs.x0.shape[0])) if tracks is None else list(tracks)
    runs = []
    for p in (prec, 2 * prec):
        with mpmath.workprec(p):
            runs.append([recursion(inputs, t) for t in idx])
    lo_x = np.array([r[0] for r in runs[0]], dtype=object)
    hi_x = np.array([r[0] for r in runs[1]], dtype=object)
    lo_P = np.array([r[1] for r in runs[0]], dtype=object)
    hi_P = np.array([r[1] for r in runs[1]], dtype=object)
    agree = np.ones(hi_x.shape[:2], dtype=bool)
    with mpmath.workprec(2 * prec):
        for a, b in ((lo_x, hi_x), (lo_P, hi_P)):
            for i in np.ndindex(*a.shape[:2]):
                pairs = zip(a[i].ravel(), b[i].ravel(), strict=True)
                diff = max(abs(mpmath.mpf(p) - mpmath.mpf(q)) for p, q in pairs)
                size = max(abs(mpmath.mpf(q)) for q in b[i].ravel())
                agree[i] &= bool(diff <= mpmath.ldexp(size, -(prec - 64)))
        x_hi, x_lo = _pairs(hi_x)
        P_hi, P_lo = _pairs(hi_P)
    return (x_hi, x_lo, P_hi, P_lo), agree
