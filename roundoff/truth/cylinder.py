"""Newton about a nearly straight station set, in fixed-point integers.

The step of :mod:`roundoff.truth.valley` that takes a ring-search point to the
stationary point of Σ(‖x − aᵢ‖ − rᵢ)² within 2^-(prec+8) of the stations' size: damped
Newton in cylindrical coordinates x = c + s·e₁ + ρ(cos θ·e₂ + sin θ·e₃) about the
stations' principal line, where the flat ring-shaped valley is straight (the module
docstring of :mod:`roundoff.truth.valley` says why).

Every quantity is an integer v standing for v·2^-F in units of 2^k (2^k the power of two
at or above the stations' size about their centroid, F = prec + WORK_BITS), so that
each product, quotient and square root rounds once, downwards, at 2^-F — the precision
mpmath carried here before, at a twentieth of the time (mpmath's numbers cost a few
microseconds an operation; Python's integers of this width a tenth of that). Only
cos θ, sin θ and the frame come from mpmath, once per step and once per case. Nothing
here certifies: the integer Cartesian Newton (:func:`roundoff.truth.range_ls.refine`)
certifies the point or refuses it, so a rounding here can cost a candidate, never a
wrong truth. No floats decide anything beyond the choice of coordinates; no I/O.
"""

from __future__ import annotations

from math import isqrt
from typing import Any

import mpmath
import numpy as np
import numpy.typing as npt

from roundoff.core import portable
from roundoff.truth import range_ls

#: Damped Newton steps at most, from a ring-search point (quadratic from there: 3–10).
MAX_STEPS = 40
#: Working bits beyond prec: the valley's flat direction amplifies rounding by 1/λ_min
#: (λ_min/λ_max down to about 2^-64 where these minimizers are still isolated).
WORK_BITS = 128
#: Below this distance from the line (relative to the stations' size) the angle is
#: ill-defined: the cylindrical route is not taken.
MIN_RADIUS = 1e-6
#: A step may raise the objective by this many units of 2^-F times (f + size²) and still
#: be taken: near the minimum Newton's decrease is as small as f's own rounding (each
#: residual rounds a few times at 2^-F, n ≤ a few dozen residuals).
SLACK_BITS = 8

Vec = list[int]
Mat = list[list[int]]


def _frame(st: npt.NDArray[np.float64]) -> tuple[list[Any], list[list[Any]]]:
    """Centroid (float64 values, exact in mpmath) and an orthonormal frame e₁, e₂, e₃
    (e₁ along the stations' principal direction) as mpmath vectors at the working
    precision."""
    c = portable.total(st, axis=0) / st.shape[0]
    _, v = portable.singular_values((st - c)[None])
    ortho: list[list[Any]] = []
    for j in range(3):  # Gram–Schmidt, twice for orthogonality to the working precision
        a = [mpmath.mpf(float(x)) for x in v[0, :, j]]
        for _ in range(2):
            for b in ortho:
                d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
                a = [a[i] - d * b[i] for i in range(3)]
        norm = mpmath.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
        ortho.append([a[i] / norm for i in range(3)])
    return [mpmath.mpf(float(x)) for x in c], ortho


def fixed(value: Any, shift: int) -> int:
    """⌊value·2^shift⌋ of an mpmath number, from its exact mantissa and exponent
    (mpmath.floor would round a number this wide to 53 bits).

    Parameters
    ----------
    value : mpmath.mpf or number
    shift : int

    Returns
    -------
    int
    """
    # Read as stored: mpmath.mpf(value) would round it to the context's precision.
    sign, man, exp, _ = (value if isinstance(value, mpmath.mpf) else mpmath.mpf(value))._mpf_
    m = -int(man) if sign else int(man)
    e = int(exp) + shift
    return m << e if e >= 0 else m >> -e


def _dot(a: Vec, b: Vec, F: int) -> int:
    return (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) >> F


def _trig(theta: int, F: int) -> tuple[int, int]:
    """cos θ and sin θ at 2^-F (θ = theta·2^-F radians)."""
    with mpmath.workprec(F + 16):
        th = mpmath.ldexp(mpmath.mpf(theta), -F)
        return fixed(mpmath.cos(th), F), fixed(mpmath.sin(th), F)


def _terms(
    q: Vec, E: list[Vec], A: list[Vec], R: Vec, F: int, W: Vec | None = None
) -> tuple[int, Vec, Mat, Vec] | None:
    """Objective (at 2^-2F), gradient and Hessian in (s, ρ, θ), and the point x (about the
    centroid), at q; None where x falls on a station. With integer weights W each
    station's terms are taken Wᵢ times (exactly as Wᵢ copies of it would give)."""
    e1, e2, e3 = E
    s, rho, th = q
    cs, sn = _trig(th, F)
    b = [(cs * e2[i] + sn * e3[i]) >> F for i in range(3)]
    t = [(cs * e3[i] - sn * e2[i]) >> F for i in range(3)]
    x = [(s * e1[i] + rho * b[i]) >> F for i in range(3)]
    one = 1 << F
    f = 0
    g = [0, 0, 0]  # at 2^-2F until the end
    diag = 0
    uu = [[0, 0, 0] for _ in range(3)]  # Σ wᵢ uᵢuᵢᵀ at 2^-3F
    for a, r, wt in zip(A, R, W or [1] * len(A), strict=True):
        d0, d1, d2 = x[0] - a[0], x[1] - a[1], x[2] - a[2]
        dist = isqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if dist == 0:
            return None
        res = dist - r
        f += wt * res * res
        u = [(d0 << F) // dist, (d1 << F) // dist, (d2 << F) // dist]
        w = (r << F) // dist
        diag += wt * (one - w)
        for i in range(3):
            g[i] += wt * res * u[i]
            wu = wt * w * u[i]
            row = uu[i]
            for j in range(3):
                row[j] += wu * u[j]
    # ½∇f = Σ res·u; ½∇²f = Σ (1 − w)·I + w·uuᵀ (w = r/dist): doubled here.
    g = [(2 * v) >> F for v in g]
    H = [[(2 * uu[i][j]) >> (2 * F) for j in range(3)] for i in range(3)]
    for i in range(3):
        H[i][i] += 2 * diag
    J = [e1, b, [(rho * t[i]) >> F for i in range(3)]]  # columns ∂x/∂s, ∂x/∂ρ, ∂x/∂θ
    gq = [_dot(g, J[k], F) for k in range(3)]
    HJ = [[_dot(H[i], J[k], F) for k in range(3)] for i in range(3)]
    Hq = [
        [(J[k][0] * HJ[0][m] + J[k][1] * HJ[1][m] + J[k][2] * HJ[2][m]) >> F for m in range(3)]
        for k in range(3)
    ]
    # The second derivatives of x(q): ∂²x/∂ρ∂θ = t, ∂²x/∂θ² = −ρ b.
    gt = _dot(g, t, F)
    Hq[1][2] += gt
    Hq[2][1] += gt
    Hq[2][2] -= (rho * _dot(g, b, F)) >> F
    return f, gq, Hq, x


def _solve(H: Mat, g: Vec, F: int) -> Vec | None:
    """H⁻¹g at 2^-F for a positive definite 3×3 H (Sylvester), else None."""
    if not (H[0][0] > 0 and H[0][0] * H[1][1] - H[0][1] * H[1][0] > 0):
        return None
    return range_ls.solve3(H, g, F)  # None unless det H > 0


def _moved(step: Vec, q: Vec, F: int) -> int:
    """A step in (s, ρ, θ) as a length: the largest of |δs|, |δρ|, |ρ δθ|."""
    return max(abs(step[0]), abs(step[1]), abs(q[1] * step[2]) >> F)


def minimize(
    stations: npt.NDArray[np.float64],
    ranges: npt.NDArray[np.float64],
    start: npt.NDArray[np.float64],
    prec: int,
    weights: Vec | None = None,
) -> list[Any] | None:
    """A stationary point of Σ Wᵢ(‖x − aᵢ‖ − rᵢ)² near ``start`` (integer weights W,
    default all 1), by damped Newton in cylindrical coordinates about the stations' line.

    Parameters
    ----------
    stations : ndarray, shape (n, 3)
        float64, exact values of the data.
    ranges : ndarray, shape (n,)
    start : ndarray, shape (3,)
    prec : int
        The point is returned within about 2^-(prec+8) of the stationary point
        (relative to the stations' size), computed at prec + WORK_BITS bits.
    weights : list of int, optional
        The stations' integer weights Wᵢ (default all 1).

    Returns
    -------
    list of 3 mpmath numbers, or None
        None where the start is on the line, a step breaks down, or the budget ends
        first (the caller then has no candidate from this start).
    """
    st = np.asarray(stations, dtype=np.float64)
    F = prec + WORK_BITS
    with mpmath.workprec(F + 64):
        c, frame = _frame(st)
        rel = [[mpmath.mpf(float(v)) - c[i] for i, v in enumerate(row)] for row in st]
        size = max(mpmath.sqrt(sum(v * v for v in a)) for a in rel)
        if not size > 0:
            return None
        k = int(mpmath.frexp(size)[1])  # 2^(k-1) ≤ size < 2^k: coordinates in units 2^k
        E = [[fixed(v, F) for v in e] for e in frame]
        A = [[fixed(v, F - k) for v in a] for a in rel]
        R = [fixed(mpmath.mpf(float(r)), F - k) for r in ranges]
        p = [fixed(mpmath.mpf(float(v)) - c[i], F - k) for i, v in enumerate(start)]
        size_f = fixed(size, F - k)
    s = _dot(p, E[0], F)
    y, z = _dot(p, E[1], F), _dot(p, E[2], F)
    rho = isqrt(y * y + z * z)
    if not rho > fixed(mpmath.mpf(MIN_RADIUS), F) * size_f >> F:
        return None
    with mpmath.workprec(F + 64):
        theta = fixed(mpmath.atan2(mpmath.mpf(z), mpmath.mpf(y)), F)
    q = [s, rho, theta]
    now = _terms(q, E, A, R, F, weights)
    if now is None:
        return None
    f, g, H, x = now
    tol = size_f >> (prec + 8)
    floor = 1 << (F - 60)
    mu = 0
    for _ in range(MAX_STEPS):
        # Stationary: the undamped Newton step (H positive definite) is below the
        # tolerance. Tested first, and apart from any decrease of f, which rounding
        # decides once the steps are that small.
        newton = _solve(H, g, F)
        if newton is not None and _moved(newton, q, F) <= tol:
            return _point(x, c, k, F)
        step: Vec | None = newton
        if mu != 0 or newton is None:
            scale = max(abs(H[0][0]), abs(H[1][1]), abs(H[2][2]))
            mu = max(mu, floor)
            damp = (mu * scale) >> F
            step = _solve(
                [[H[i][j] + (damp if i == j else 0) for j in range(3)] for i in range(3)], g, F
            )
        if step is None:
            mu *= 4
            continue
        q_new = [q[j] - step[j] for j in range(3)]
        nxt = _terms(q_new, E, A, R, F, weights)
        if nxt is not None and nxt[0] <= f + ((f + size_f * size_f) >> (F - SLACK_BITS)):
            q, (f, g, H, x) = q_new, nxt
            mu = mu // 8 if mu > floor else 0
        else:
            mu = max(4 * mu, floor)
    return None


def _point(x: Vec, c: list[Any], k: int, F: int) -> list[Any]:
    """x (about the centroid, at 2^-F in units 2^k) as mpmath numbers in the data's
    coordinates, to F + 64 bits."""
    with mpmath.workprec(F + 64):
        return [c[i] + mpmath.ldexp(mpmath.mpf(x[i]), k - F) for i in range(3)]
