"""Exact minimizers of the squared-range and the linearized least-squares objectives.

One case at a time, in Python integers: the stations and ranges are floats scaled
to integers by a common power of two (:mod:`roundoff.truth.dyadic`), then centred
exactly (ãᵢ = n·Aᵢ − ΣA, R̃ᵢ = n·Rᵢ), so that the problem

    min_x Σ (‖x − ãᵢ‖² − R̃ᵢ²)²

(squared-range least squares, SR-LS; Beck, Stoica & Li, IEEE TSP 56(5), 2008) has
the Lagrange form x(μ) = −(S + μI)⁻¹ v / 2 with S = Σ ãᵢãᵢᵀ, v = Σ bᵢ ãᵢ,
bᵢ = R̃ᵢ² − ‖ãᵢ‖², B = Σ bᵢ, and the constraint ‖x‖² = (B + 2μ)/n. Its global
minimizer is the μ > −σ_min(S) where the secular function
φ(μ) = ‖x(μ)‖² − (B + 2μ)/n, strictly decreasing there, vanishes (Beck et al.,
Theorem 3.2). Multiplied by 4n·det(S + μI)² it is an integer polynomial of degree 7,

    P(μ) = n ‖adj(S + μI) v‖² − 4 (B + 2μ) det(S + μI)²,

whose largest real root is that μ (Larsson et al., arXiv 2502.18135, make the same
observation as an eigenvalue problem). The root is bracketed and refined with
exact sign evaluations at dyadic points; no floating-point number decides
anything (a float is used only as the first guess of Newton's iteration).

Coplanar stations (det S = 0) are Beck's hard case: the minimizer is on the plane
(μ > 0) or a mirror pair x_p ± t·ν̂ off it (μ = 0). No floats, no I/O.
"""

from __future__ import annotations

import functools
import math
from math import isqrt
from typing import Any

from roundoff.core.status import Status
from roundoff.truth.intmat import adj, cross, det, matvec, minors2, plane_normal, positive_definite

Poly = list[int]  # coefficients, lowest degree first
Vec = list[int]
Mat = list[list[int]]

#: Fractional bits of the root μ beyond the scale of its neighbourhood.
ROOT_BITS = 230


def _pmul(a: Poly, b: Poly) -> Poly:
    out = [0] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        if x:
            for j, y in enumerate(b):
                out[i + j] += x * y
    return out


def _padd(a: Poly, b: Poly) -> Poly:
    if len(a) < len(b):
        a, b = b, a
    return [x + (b[i] if i < len(b) else 0) for i, x in enumerate(a)]


def _scaled_eval(p: Poly, m: int, e: int) -> int:
    """2^(e·deg p) · p(m / 2^e), exactly: it has the sign of p at the dyadic point."""
    acc = 0
    shift = 0
    for c in reversed(p):
        acc = acc * m + (c << shift)
        shift += e
    return acc


def _derivative(p: Poly) -> Poly:
    return [j * c for j, c in enumerate(p)][1:] or [0]


def _norm2_poly(vecs: list[Poly]) -> Poly:
    out: Poly = [0]
    for p in vecs:
        out = _padd(out, _pmul(p, p))
    return out


def _root(p: Poly, lo: int, hi: int, e: int) -> int:
    """Narrow a bracket of p's sign change, p(lo/2^e) > 0 > p(hi/2^e), to width 1.

    Newton's steps from a float guess while they stay inside the bracket and at least
    halve from one step to the next, bisection otherwise (Numerical Recipes' rtsafe);
    every sign is exact. Returns the lower end of the last bracket (or the exact root).
    """
    dp = _derivative(p)
    m = _float_guess(p, lo, hi, e)
    last = hi - lo
    while hi - lo > 1:
        f = _scaled_eval(p, m, e)
        if f == 0:
            return m
        if f > 0:
            lo = m
        else:
            hi = m
        d = _scaled_eval(dp, m, e)
        dx = f // d if d else 0
        step = m - dx
        if d != 0 and abs(dx) <= 1:
            # Converged to the last unit: close the bracket around the step.
            for probe in (step - 1, step, step + 1):
                if lo < probe < hi:
                    if _scaled_eval(p, probe, e) > 0:
                        lo = probe
                    else:
                        hi = probe
            step = (lo + hi) // 2
        elif d == 0 or not lo < step < hi or 2 * abs(dx) > last:
            step = (lo + hi) // 2
            dx = m - step
        last = max(abs(dx), 1)
        m = step
    return lo


def _as_float(c: int, shift: int) -> float:
    """c · 2^shift as a float (to about 60 bits), whatever the size of c."""
    b = abs(c).bit_length() - 60
    return math.ldexp(float(c >> b), shift + b) if b > 0 else math.ldexp(float(c), shift)


def _float_guess(p: Poly, lo: int, hi: int, e: int) -> int:
    """Where p changes sign in (lo, hi)/2^e, to float precision, as an m at scale e.

    Only a starting point for the exact iteration: in t = μ / 2^s, s the bracket's
    size, the coefficients are floats of moderate range.
    """
    try:
        m = _float_newton(p, lo, hi, e)
    except (OverflowError, ZeroDivisionError):  # a guess only: bisect from the middle
        return (lo + hi) // 2
    return m if lo < m < hi else (lo + hi) // 2


def _float_newton(p: Poly, lo: int, hi: int, e: int) -> int:
    """Newton–bisection on p in floats (see :func:`_float_guess`); may overflow."""
    s = max(abs(lo), abs(hi)).bit_length() - e
    top = max(abs(c).bit_length() + s * j for j, c in enumerate(p))
    q = [_as_float(c, s * j - top) for j, c in enumerate(p)]
    a, b = _as_float(lo, -e - s), _as_float(hi, -e - s)
    t = 0.5 * (a + b)
    for _ in range(100):
        f = dq = 0.0
        for c in reversed(q):
            dq = dq * t + f
            f = f * t + c
        if f > 0:
            a = t
        elif f < 0:
            b = t
        else:
            break
        step = t - f / dq if dq != 0.0 else 0.5 * (a + b)
        step = step if a < step < b else 0.5 * (a + b)
        if abs(step - t) <= 1e-16 * abs(t):
            break
        t = step
    return int(math.ldexp(t, e + s))


def _lagrange_poly(S: Mat, v: Vec, B: int, n: int) -> tuple[list[Poly], Poly, Poly]:
    """adj(S + μI)·v, det(S + μI) and P(μ) as integer polynomials in μ."""
    t1 = S[0][0] + S[1][1] + S[2][2]
    t2 = minors2(S)
    Sv = matvec(S, v)
    adjv = matvec(adj(S), v)
    # adj(S + μI) = μ² I + μ (tr S · I − S) + adj S for a 3×3 S.
    N = [[adjv[j], t1 * v[j] - Sv[j], v[j]] for j in range(3)]
    q = [det(S), t2, t1, 1]
    P = _padd(_pmul([n], _norm2_poly(N)), _pmul([-4 * B, -8], _pmul(q, q)))
    return N, q, P


def _point(N: list[Poly], q: Poly, m: int, e: int, C: Vec, n: int) -> tuple[Vec, int]:
    """(C + x̃)/n as numerators over a denominator, in the input's integer unit, with
    x̃ = −adj(S + μI)v / (2 det(S + μI)) at μ = m / 2^e."""
    qe = _scaled_eval(q, m, e)
    Ne = [_scaled_eval(Nj, m, e) for Nj in N]
    # deg N = deg q − 1: x̃ = −2^e N_e / (2 q_e).
    return [2 * qe * C[j] - (Ne[j] << e) for j in range(3)], 2 * n * qe


def _upper_bracket(P: Poly, e: int, start: int) -> int:
    hi = max(start, 1) << e
    while _scaled_eval(P, hi, e) >= 0:
        hi <<= 4
    return hi


def _lower_bracket(S: Mat, P: Poly, e: int, floor: int) -> int | None:
    """A point of (−σ_min(S), μ*) at scale e, or None (Beck's hard case)."""
    low, high = -(floor << e), 0  # S + low·I is not positive definite; P(high) < 0
    for _ in range(4 * e + 4 * floor.bit_length() + 64):
        mid = (low + high) // 2
        if not positive_definite(S, mid, e):
            low = mid
        elif _scaled_eval(P, mid, e) > 0:
            return mid
        else:
            high = mid
        if high - low <= 1:
            break
    return None


def _scale_bits(S: Mat, t2: int, t3: int) -> int:
    # Fractional bits of μ that resolve it far below the smallest eigenvalue of S.
    t1 = S[0][0] + S[1][1] + S[2][2]
    # σ_min ≥ det S / (tr S)², and in the plane of coplanar stations σ_min ≥ t₂ / tr S.
    ref = t3.bit_length() - 2 * t1.bit_length() if t3 else t2.bit_length() - t1.bit_length()
    return max(ROOT_BITS - ref, 16)


#: What a case function returns: (status, upper numerators, lower numerators, den) with
#: each coordinate = numerator / den in the integer unit of its input (den 0: no answer).
Answer = tuple[int, Vec, Vec, int]

DEGENERATE = int(Status.DEGENERATE_STATIONS)
COPLANAR = int(Status.COPLANAR_STATIONS)
UNSOLVED = int(Status.NOT_CONVERGED)
_NONE: Answer = (DEGENERATE, [0, 0, 0], [0, 0, 0], 0)


def _centred(A: list[Vec], R: list[int], W: Vec | None = None) -> tuple[int, Vec, Mat, Vec, int]:
    """n = ΣWᵢ (the count unweighted), C = ΣWᵢaᵢ, S = ΣWᵢãᵢãᵢᵀ, v = ΣWᵢbᵢãᵢ, B = ΣWᵢbᵢ
    (ãᵢ = n·aᵢ − C, bᵢ = (n·rᵢ)² − ‖ãᵢ‖²): about the weighted centroid the weighted
    objective has the unweighted form with n → ΣWᵢ (Σwᵢãᵢ = 0), so all below holds."""
    Wt = [1] * len(A) if W is None else W
    n = sum(Wt)
    C = [sum(w * a[j] for a, w in zip(A, Wt, strict=True)) for j in range(3)]
    S = [[0] * 3 for _ in range(3)]
    v = [0, 0, 0]
    B = 0
    for a, r, w in zip(A, R, Wt, strict=True):
        c = [n * a[0] - C[0], n * a[1] - C[1], n * a[2] - C[2]]
        b = (n * r) ** 2 - c[0] * c[0] - c[1] * c[1] - c[2] * c[2]
        B += w * b
        for i in range(3):
            v[i] += w * b * c[i]
            for j in range(i, 3):
                S[i][j] += w * c[i] * c[j]
    for i in range(3):
        for j in range(i):
            S[i][j] = S[j][i]
    return n, C, S, v, B


def squared_case(A: list[Vec], R: list[int], prec: int, W: Vec | None = None) -> Answer:
    """The exact global minimizer of Σ Wᵢ(‖x − aᵢ‖² − rᵢ²)² for integer stations and ranges
    (and positive integer weights: all 1 by default).

    Parameters
    ----------
    A : list of n integer 3-vectors
        The stations.
    R : list of n ints
        The ranges.
    prec : int
        Bits of the square root in the mirror (coplanar) case.
    W : list of n positive ints, optional
        Per-station weights (the ratios of 1/σᵢ² as exact integers).

    Returns
    -------
    Answer
        Status 0, or COPLANAR (both mirror minimizers; equal where the minimizer is on
        the stations' plane), DEGENERATE (collinear: a circle of minimizers, no answer),
        Beck's hard case off a plane (mirror-symmetric stations): status 0 with the two
        minimizers as upper and lower; UNSOLVED where no exact hard case is found.
    """
    # The range truth starts from the squared minimizers of the same cases that the squared
    # truth has just solved (a sweep asks for both): solved once. The answer's vectors are
    # copied out, so that no caller can change the kept one.
    Wk = None if W is None or all(w == 1 for w in W) else tuple(W)
    status, U, L, den = _squared_kept(tuple(tuple(a) for a in A), tuple(R), prec, Wk)
    return status, list(U), list(L), den


@functools.lru_cache(maxsize=4096)
def _squared_kept(A: tuple[Any, ...], R: tuple[int, ...], prec: int, W: Any) -> Answer:
    """:func:`squared_case` of hashable inputs, the last few thousand kept."""
    return _squared_case([list(a) for a in A], list(R), prec, None if W is None else list(W))


def _squared_case(A: list[Vec], R: list[int], prec: int, W: Vec | None = None) -> Answer:
    """:func:`squared_case`, computed."""
    n, C, S, v, B = _centred(A, R, W)
    t2, t3 = minors2(S), det(S)
    if t2 == 0:
        return _NONE
    e = _scale_bits(S, t2, t3)
    if t3 == 0:
        return _coplanar(A, n, C, S, v, B, e, prec)
    N, q, P = _lagrange_poly(S, v, B, n)
    at0 = P[0]
    if at0 == 0:
        m = 0
    elif at0 > 0:
        m = _root(P, 0, _upper_bracket(P, e, S[0][0] + S[1][1] + S[2][2]), e)
    else:
        lo = _lower_bracket(S, P, e, S[0][0] + S[1][1] + S[2][2])
        if lo is None:
            return _hard_case(n, C, S, N, v, B, prec)
        m = _root(P, lo, 0, e)
    num, den = _point(N, q, m, e, C, n)
    return (0, num, list(num), den)


def _hard_case(n: int, C: Vec, S: Mat, N: list[Poly], v: Vec, B: int, prec: int) -> Answer:
    """Beck's hard case off a plane: φ has no root in (−λ₁, 0) because v is orthogonal
    to the eigenvector w of S's smallest eigenvalue λ₁ (mirror-symmetric stations with
    pairwise equal ranges). Then μ* = −λ₁ and the minimizers are the mirror pair
    x_p ± t·ŵ, x_p = −(S − λ₁I)⁺v / 2, t² = (B − 2λ₁)/n − ‖x_p‖² (Beck, Stoica & Li 2008,
    Section III). Exactly: S has integer entries and q(μ) = det(S + μI) is monic, so an
    exact hard case (v ⊥ w with v ≠ 0) needs λ₁ rational, hence an integer; it is
    found by bisection on positive definiteness and checked by q(−λ₁) = 0 and
    adj(S − λ₁I)v = 0. Anything else stays UNSOLVED.

    Returns both minimizers, ``upper`` on the side w points to (w's first non-zero
    coordinate made positive), status 0; t is truncated at ``prec`` fractional bits as
    in the coplanar case.
    """
    unsolved: Answer = (UNSOLVED, [0, 0, 0], [0, 0, 0], 0)
    lo, hi = -(S[0][0] + S[1][1] + S[2][2]), 0  # S + lo·I is not positive definite
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if positive_definite(S, mid, 0) else (mid, hi)
    m0 = lo  # λ₁ = −m0 if λ₁ is an integer
    Sm = [[S[i][j] + (m0 if i == j else 0) for j in range(3)] for i in range(3)]
    if det(Sm) != 0 or any(_scaled_eval(Nj, m0, 0) != 0 for Nj in N):
        return unsolved
    rows = Sm
    w = [0, 0, 0]
    for a, b in ((0, 1), (0, 2), (1, 2)):
        w = cross(rows[a], rows[b])
        if any(w):
            break
    if not any(w):
        return unsolved  # λ₁ is a double eigenvalue: a circle of minimizers
    if next(c for c in w if c) < 0:
        w = [-c for c in w]
    M = [[Sm[i][j] + w[i] * w[j] for j in range(3)] for i in range(3)]
    D = det(M)  # M = S − λ₁I + wwᵀ is positive definite; M x_p = −v/2 with x_p ⊥ w
    u = matvec(adj(M), v)  # x_p = −u / (2D)
    T = 4 * D * D * (B + 2 * m0) - n * (u[0] ** 2 + u[1] ** 2 + u[2] ** 2)  # = 4nD²t²
    if D <= 0 or T < 0:
        return unsolved
    upper, lower, den = _mirror_pair(n, C, u, D, T, w, prec)
    return (0, upper, lower, den)


def _mirror_pair(n: int, C: Vec, u: Vec, D: int, T: int, nu: Vec, f: int) -> tuple[Vec, Vec, int]:
    """Numerators of (C + x_p ± t·ν̂)/n over their denominator, x_p = −u/(2D) and
    T = 4nD²t² ≥ 0 (centred, scaled coordinates): t·ν̂_j = sign(ν_j)·sqrt(T ν_j² /
    (4 n D² ‖ν‖²)), truncated at f fractional bits."""
    nn = nu[0] ** 2 + nu[1] ** 2 + nu[2] ** 2
    den = (2 * n * D) << f
    upper, lower = [], []
    for j in range(3):
        lift = isqrt((T * nu[j] ** 2 << (2 * f)) // (4 * n * D * D * nn)) if T > 0 else 0
        lift = lift if nu[j] >= 0 else -lift
        centre = (2 * D * C[j] - u[j]) << f
        upper.append(centre + 2 * D * lift)
        lower.append(centre - 2 * D * lift)
    return upper, lower, den


def _coplanar(A: list[Vec], n: int, C: Vec, S: Mat, v: Vec, B: int, e: int, prec: int) -> Answer:
    # In the plane S has eigenvalues σ₁, σ₂ > 0 and v lies in it, so adj(S + μI)v and
    # det(S + μI) share the factor μ: what is left is the plane's own secular equation.
    t1, t2 = S[0][0] + S[1][1] + S[2][2], minors2(S)
    Sv = matvec(S, v)
    N = [[t1 * v[j] - Sv[j], v[j]] for j in range(3)]
    q = [t2, t1, 1]
    P = _padd(_pmul([n], _norm2_poly(N)), _pmul([-4 * B, -8], _pmul(q, q)))
    if P[0] > 0:
        # φ(0⁺) > 0: the minimizer is on the plane, at the root μ* > 0.
        m = _root(P, 0, _upper_bracket(P, e, t1), e)
        num, den = _point(N, q, m, e, C, n)
        return (COPLANAR, num, list(num), den)
    # μ* = 0: x_p ± t·ν̂ with t² = B/n − ‖x_p‖², x_p = −w / (2 t₂), w = t₁v − Sv.
    w = [N[j][0] for j in range(3)]
    T = 4 * B * t2 * t2 - n * (w[0] ** 2 + w[1] ** 2 + w[2] ** 2)  # = 4 n t₂² t² ≥ 0
    upper, lower, den = _mirror_pair(n, C, w, t2, T, plane_normal(A), prec)
    return (COPLANAR, upper, lower, den)


def linear_case(A: list[Vec], R: list[int], centred: bool) -> Answer:
    """The exact least-squares solution of the linearized (difference-of-spheres) system.

    Parameters
    ----------
    A : list of n integer 3-vectors
    R : list of n ints
    centred : bool
        Subtract the mean sphere (equivalently: leave ‖x‖² free in SR-LS) instead of
        the first one.

    Returns
    -------
    Answer
        Status 0, or DEGENERATE|COPLANAR where the system has no unique solution.
    """
    if centred:
        n, C, S, v, _ = _centred(A, R)
        t3 = det(S)
        if t3 == 0:
            return (DEGENERATE | COPLANAR, [0, 0, 0], [0, 0, 0], 0)
        av = matvec(adj(S), v)
        num = [2 * t3 * C[j] - av[j] for j in range(3)]
        return (0, num, list(num), 2 * n * t3)
    G = [[0] * 3 for _ in range(3)]
    h = [0, 0, 0]
    for a, r in zip(A[1:], R[1:], strict=True):
        d = [a[i] - A[0][i] for i in range(3)]
        c = d[0] ** 2 + d[1] ** 2 + d[2] ** 2 - r * r + R[0] * R[0]
        for i in range(3):
            h[i] += c * d[i]
            for j in range(3):
                G[i][j] += d[i] * d[j]
    g3 = det(G)
    if g3 == 0:
        return (DEGENERATE | COPLANAR, [0, 0, 0], [0, 0, 0], 0)
    ah = matvec(adj(G), h)
    num = [2 * g3 * A[0][j] + ah[j] for j in range(3)]
    return (0, num, list(num), 2 * g3)
