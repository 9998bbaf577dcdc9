"""The kernel of ``compensated_newton`` (:mod:`roundoff.multi.compensated`): damped Newton
on the range objective Σ(‖x − aᵢ‖ − rᵢ)², one case at a time, compiled.

Where the plain residuals are noise it works in double-word arithmetic: the stations
relative to their centroid are kept exactly as pairs (TwoSum), each residual is
(‖x − aᵢ‖² − rᵢ²)/(‖x − aᵢ‖ + rᵢ) with the numerator a double-word difference rounded
once, and the gradient Σ (x − aᵢ)·ρᵢ/‖x − aᵢ‖ is accumulated in double words wherever its
plain rounding could move the step by more than u/4 of the scale (a bound from λ_min ≥
det H / tr² H decides). The iteration starts with plain residuals and changes to these
once its step is below √u of the scale. The plain residuals carry an error
of u·(‖x − aᵢ‖ + rᵢ), which a flat valley's 1/λ_min turns into centimetres; these carry
u·|ρᵢ|, and the gradient's error is then along each (x − aᵢ), not across the valley. The
Hessian Σ(1 − qᵢ)uᵢuᵢᵀ + (Σqᵢ)I (uᵢ the unit vectors, qᵢ = ρᵢ/‖x − aᵢ‖) needs only the
working precision: it sets the step, the gradient sets where the iteration stops.

Nearly collinear stations leave a ring-shaped valley about their line, which no step in
Cartesian coordinates can follow (a step along its tangent leaves the ring and is
refused; measured: the numpy ``newton`` NOT_CONVERGED in 39 of 40 cases at 1e-9). There
the iteration runs in local cylindrical coordinates (s along the line, ρ from it, arc
length t about it), in which the ring is straight; the tangent–tangent curvature is
computed from the stations' offsets from the line, not as the difference of two sums of
the size of the residuals that cancel there.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.kernels.jit import half_eps, inline_kernel, like
from roundoff.kernels.llvm_ops import fma
from roundoff.methods.compiled._double_word import add, fast_two_sum, two_sum

#: Iterations at most per start (Newton converges quadratically; damped steps from a
#: poor start take a few dozen).
MAX_ITER = 120
#: Plain-residual iterations at most before the double-word ones (Cartesian only).
PLAIN_STEPS = 12


@inline_kernel
def _spd_solve(M: Any, b: Any, x: Any) -> bool:
    """x = M⁻¹b for symmetric 3×3 M by its adjugate; False where M is not positive
    definite (a leading minor ≤ 0, Sylvester's test). One division where Cholesky takes
    three square roots and six (the Newton system's solve was a third of an iteration):
    the step's relative error stays of the order κ(M)·u, which only the iteration's
    speed depends on — where it stops is set by the gradient."""
    zero = like(M[0, 0], 0.0)
    m00, m01, m02, m11, m12, m22 = M[0, 0], M[0, 1], M[0, 2], M[1, 1], M[1, 2], M[2, 2]
    c22 = m00 * m11 - m01 * m01
    if not (m00 > zero and c22 > zero):
        return False
    c00 = m11 * m22 - m12 * m12
    c01 = m02 * m12 - m01 * m22
    c02 = m01 * m12 - m02 * m11
    det = m00 * c00 + m01 * c01 + m02 * c02
    if not (det > zero):
        return False
    c11 = m00 * m22 - m02 * m02
    c12 = m01 * m02 - m00 * m12
    x[0] = (c00 * b[0] + c01 * b[1] + c02 * b[2]) / det
    x[1] = (c01 * b[0] + c11 * b[1] + c12 * b[2]) / det
    x[2] = (c02 * b[0] + c12 * b[1] + c22 * b[2]) / det
    return bool(np.isfinite(x[0]) and np.isfinite(x[1]) and np.isfinite(x[2]))


@inline_kernel
def two_square(a: Any) -> Any:
    """a² as a double word: the error of the rounded square is representable unless it
    falls below the subnormal range, and one fused multiply-add gives it exactly — the
    same bits as Dekker's product wherever that one is exact, in 2 operations, not 9
    (``multilaterate`` keeps every case within 2^±256, float32 2^±32, of magnitude 1)."""
    p = a * a
    return (p, fma(a, a, -p))


@inline_kernel
def _two_prod(a: Any, b: Any) -> Any:
    """a·b as a double word, exactly, as :func:`two_square`."""
    p = a * b
    return (p, fma(a, b, -p))


@inline_kernel
def _evaluate(
    x: Any,
    xl: Any,
    hi: Any,
    lo: Any,
    r: Any,
    rr: Any,
    dh: Any,
    dl: Any,
    dist: Any,
    rho: Any,
    dw: bool,
    wt: Any,
) -> Any:
    """Residuals at x + xl (centred; xl the low part of a double-word point, 0 in Cartesian
    iterations), rr = (hi, lo) the double-word squares of r. Fills x − aᵢ (dh + dl, exactly
    where dw), the lengths and the residuals: in double words rounded once where dw, else
    plain.
    Returns (Σwᵢρᵢ², a bound on its rounding error), wt the station weights."""
    zero = like(x[0], 0.0)
    n = r.shape[0]
    u = half_eps(x[0])
    # How far each ρᵢ may be off: u|ρᵢ| from its last rounding, and u (plain) or u²
    # (double words) of the lengths it is the difference of.
    eps = u * u if dw else u
    total, noise = zero, zero
    for i in range(n):
        if not dw:
            t = zero
            for k in range(3):
                d = x[k] - hi[i, k]
                dh[i, k], dl[i, k] = d, zero
                t += d * d
            dist[i] = np.sqrt(t)
            rho[i] = dist[i] - r[i]
            # wᵢ first: with wᵢ = 1 the same bits as unweighted.
            total += wt[i] * rho[i] * rho[i]
            e = u * abs(rho[i]) + eps * (dist[i] + r[i])
            noise += wt[i] * (like(x[0], 2.0) * abs(rho[i]) + e) * e
            continue
        # ‖d‖² of the exact d = s + e: three non-negative double-word squares, their high
        # parts summed by TwoSum (no cancellation: the low parts are added plainly).
        lo2 = zero
        ssum = zero
        for k in range(3):
            s, e = two_sum(x[k], -hi[i, k])
            s, e = fast_two_sum(s, e + (xl[k] - lo[i, k]))
            dh[i, k], dl[i, k] = s, e
            p, pe = two_square(s)
            ssum, t = two_sum(ssum, p)
            lo2 += pe + like(x[0], 2.0) * s * e + t
        acc = fast_two_sum(ssum, lo2)
        # ρ = (‖d‖² − r²)/(‖d‖ + r): the numerator a double-word difference rounded
        # once, so ρ is within a few u of itself, not of ‖d‖ + r.
        num = add(acc, (-rr[0][i], -rr[1][i]))
        dist[i] = np.sqrt(acc[0])
        den = dist[i] + r[i]
        rho[i] = (num[0] + num[1]) / den if den > zero else dist[i] - r[i]
        total += wt[i] * rho[i] * rho[i]
        e = like(x[0], 4.0) * u * abs(rho[i]) + eps * (dist[i] + r[i])
        noise += wt[i] * (like(x[0], 2.0) * abs(rho[i]) + e) * e
    return total, noise + like(x[0], n) * u * total


@inline_kernel
def _derivatives(
    dh: Any, dl: Any, dist: Any, rho: Any, g: Any, H: Any, q: Any, dw: bool, scale: Any, wt: Any
) -> None:
    """The gradient Σ(x − aᵢ)qᵢ (into g; where dw, accumulated in double words and
    rounded once unless its plain rounding cannot matter at ``scale``) and the Hessian
    Σ(wᵢ − qᵢ)uᵢuᵢᵀ + (Σqᵢ)I, qᵢ = wᵢρᵢ/‖x − aᵢ‖ (into q), wt the station weights."""
    zero = like(g[0], 0.0)
    one = like(g[0], 1.0)
    n = rho.shape[0]
    h00, h01, h02, h11, h12, h22, qs = zero, zero, zero, zero, zero, zero, zero
    g0, g1, g2, gerr = zero, zero, zero, zero
    for i in range(n):
        inv = one / dist[i] if dist[i] > zero else zero
        qi = wt[i] * rho[i] * inv
        q[i] = qi
        qs += qi
        if dist[i] > zero:
            wi = wt[i] - qi
            u0, u1, u2 = dh[i, 0] * inv, dh[i, 1] * inv, dh[i, 2] * inv
            h00 += wi * u0 * u0
            h01 += wi * u0 * u1
            h02 += wi * u0 * u2
            h11 += wi * u1 * u1
            h12 += wi * u1 * u2
            h22 += wi * u2 * u2
        g0 += dh[i, 0] * qi
        g1 += dh[i, 1] * qi
        g2 += dh[i, 2] * qi
        if dw:  # the plain gradient's rounding bound decides only there
            gerr += (abs(dh[i, 0]) + abs(dh[i, 1]) + abs(dh[i, 2])) * abs(qi)
    H[0, 0], H[1, 1], H[2, 2] = h00 + qs, h11 + qs, h22 + qs
    H[0, 1], H[0, 2], H[1, 2] = h01, h02, h12
    H[1, 0], H[2, 0], H[2, 1] = h01, h02, h12
    g[0], g[1], g[2] = g0, g1, g2
    if not dw:
        return
    # The plain gradient's rounding, ≤ (n + 2)u·Σ‖dᵢ‖₁|qᵢ|, moves Newton's step by at most
    # that over λ_min ≥ det H / tr(H)² (the other two eigenvalues' product is below
    # tr²): where that is below u/4 of the scale, the plain gradient decides nothing the
    # double words would change (and where det H is within rounding of 0, it might).
    u = half_eps(g[0])
    tr = abs(H[0, 0]) + abs(H[1, 1]) + abs(H[2, 2])
    det = (
        H[0, 0] * (H[1, 1] * H[2, 2] - h12 * h12)
        - h01 * (h01 * H[2, 2] - h12 * h02)
        + h02 * (h01 * h12 - H[1, 1] * h02)
    )
    bound = like(g[0], n + 2.0) * u * gerr
    if det > like(g[0], 64.0) * u * tr * tr * tr and bound * tr * tr <= u * scale * det / like(
        g[0], 4.0
    ):
        return
    # Ogita, Rump and Oishi's Dot2: each product's high part summed by TwoSum, every
    # error (the products', the sums', the points' low parts dl·q) summed plainly; as
    # accurate as in twice the working precision, then rounded once — a third of the
    # operations of a double-word accumulation.
    for k in range(3):
        s, c = zero, zero
        for i in range(n):
            p, e = _two_prod(dh[i, k], q[i])
            s, t = two_sum(s, p)
            c += t + (e + dl[i, k] * q[i])
        g[k] = s + c


@inline_kernel
def _local(
    x: Any, E: Any, g: Any, H: Any, hi: Any, dist: Any, q: Any, P: Any, M: Any, b: Any, wt: Any
) -> Any:
    """Cylindrical coordinates about the axis E through the centroid at x: the frame
    (rows of P: E, p, q̂), the right-hand side −∇ (into b) and the Hessian (into M) in the
    coordinates (s, ρ, t = arc length about the axis). Returns ρ (0: x on the axis)."""
    zero = like(x[0], 0.0)
    s = x[0] * E[0] + x[1] * E[1] + x[2] * E[2]
    px, py, pz = x[0] - s * E[0], x[1] - s * E[1], x[2] - s * E[2]
    rho = np.sqrt(px * px + py * py + pz * pz)
    if not (rho > zero):
        return zero
    P[0, 0], P[0, 1], P[0, 2] = E[0], E[1], E[2]
    P[1, 0], P[1, 1], P[1, 2] = px / rho, py / rho, pz / rho
    P[2, 0] = E[1] * P[1, 2] - E[2] * P[1, 1]
    P[2, 1] = E[2] * P[1, 0] - E[0] * P[1, 2]
    P[2, 2] = E[0] * P[1, 1] - E[1] * P[1, 0]
    for a in range(3):
        b[a] = -(P[a, 0] * g[0] + P[a, 1] * g[1] + P[a, 2] * g[2])
        for c in range(3):
            acc = zero
            for k in range(3):
                for m in range(3):
                    acc += P[a, k] * H[k, m] * P[c, m]
            M[a, c] = acc
    # The rows of t, written out: ∂²f/∂t² = q̂ᵀHq̂ − g·p/ρ, whose two sums of the
    # residuals' size cancel on the valley floor, is Σ(1 − qᵢ)(q̂·dᵢ/‖dᵢ‖)² + Σqᵢ(p·aᵢ)/ρ
    # (q̂·x = 0, p·x = ρ); ∂²f/∂s∂t = Σ(1 − qᵢ)(E·dᵢ)(q̂·dᵢ)/‖dᵢ‖² and ∂²f/∂ρ∂t =
    # Σ(1 − qᵢ)(p·dᵢ)(q̂·dᵢ)/‖dᵢ‖² + g·q̂/ρ, with q̂·dᵢ = −q̂·aᵢ. Each term is of the size
    # of the stations' offsets from the line, where the entries of the Cartesian H carry
    # errors of u‖H‖ that would swamp them (float32: the Schur complement was noise and the
    # step along the ring too short, 133 units from the minimizer).
    tt, st, rt = zero, zero, zero
    for i in range(hi.shape[0]):
        if dist[i] > zero:
            qa = -(P[2, 0] * hi[i, 0] + P[2, 1] * hi[i, 1] + P[2, 2] * hi[i, 2]) / dist[i]
            pa = P[1, 0] * hi[i, 0] + P[1, 1] * hi[i, 1] + P[1, 2] * hi[i, 2]
            ea = (s - (E[0] * hi[i, 0] + E[1] * hi[i, 1] + E[2] * hi[i, 2])) / dist[i]
            wi = wt[i] - q[i]
            tt += wi * qa * qa + q[i] * pa / rho
            st += wi * ea * qa
            rt += wi * ((rho - pa) / dist[i]) * qa
    M[2, 2] = tt
    M[0, 2], M[2, 0] = st, st
    M[1, 2] = rt - b[2] / rho
    M[2, 1] = M[1, 2]
    return rho


@inline_kernel
def _trial(x: Any, xl: Any, step: Any, cyl: bool, P: Any, rho: Any, out: Any, outl: Any) -> bool:
    """The point a step leads to: Cartesian (plain), or (δs, δρ, δt) about the axis, the
    angle by Cayley's rational rotation, its displacement added to the double-word point
    x + xl (into out + outl: a float32 point about a line 1e-6 thin was 38 units off for
    want of its low part alone). False where it leaves ρ > 0 or is not finite."""
    zero = like(x[0], 0.0)
    one = like(x[0], 1.0)
    two = like(x[0], 2.0)
    if not cyl:
        for k in range(3):
            out[k] = x[k] + step[k]
            outl[k] = zero
    else:
        rn = rho + step[1]
        if not (rn > zero):
            return False
        tau = step[2] / (two * rho)
        den = one + tau * tau
        # cos − 1 and sin of the turn, the first without cancelling: −2τ²/(1 + τ²).
        cm1, cp, sp = -two * tau * tau / den, (one - tau * tau) / den, two * tau / den
        radial = rho * cm1 + step[1] * cp
        for k in range(3):
            move = step[0] * P[0, k] + radial * P[1, k] + rn * sp * P[2, k]
            hi, e = two_sum(x[k], move)
            out[k], outl[k] = fast_two_sum(hi, e + xl[k])
    return bool(np.isfinite(out[0]) and np.isfinite(out[1]) and np.isfinite(out[2]))


@inline_kernel
def _system(
    x: Any,
    E: Any,
    cyl: bool,
    g: Any,
    H: Any,
    hi: Any,
    dist: Any,
    q: Any,
    P: Any,
    M: Any,
    b: Any,
    wt: Any,
) -> Any:
    """The Newton system M·step = b in the iteration's coordinates: Cartesian (H, −g), or
    about the axis E (:func:`_local`, whose ρ it returns; 0 in Cartesian ones)."""
    if cyl:
        return _local(x, E, g, H, hi, dist, q, P, M, b, wt)
    for a in range(3):
        b[a] = -g[a]
        for c in range(3):
            M[a, c] = H[a, c]
    return like(x[0], 0.0)


@inline_kernel
def _damped_solve(M: Any, b: Any, lam: Any, Md: Any, step: Any) -> Any:
    """(M + λ·tr(M)/3·I) step = b by its adjugate, λ raised tenfold (from 1e-8) until that
    matrix is positive definite; returns (solved, λ)."""
    zero = like(b[0], 0.0)
    floor = like(b[0], 1e-8)
    tr = (abs(M[0, 0]) + abs(M[1, 1]) + abs(M[2, 2])) / like(b[0], 3.0)
    if not (tr > zero):
        tr = like(b[0], 1.0)
    for _ in range(40):
        for a in range(3):
            for c in range(3):
                Md[a, c] = M[a, c]
            Md[a, a] += lam * tr
        if _spd_solve(Md, b, step):
            return True, lam
        lam = floor if lam < floor else lam * like(b[0], 10.0)
    return False, lam


@inline_kernel
def _verdict(length: Any, prev: Any, undamped: bool, cyl: bool, dw: bool, scale: Any) -> Any:
    """What an undamped step of ``length`` (the previous undamped Cartesian one ``prev``,
    0 if none) decides: (at rest, switch to the double words, the new ``prev``).

    Newton's rate C = s_k / s_(k−1)², from the last two undamped Cartesian steps, predicts
    what the step leaves, taken 4 times: 4·C·s². At rest (double words): the step is
    within 8u of the scale, or within √u of it and predicted to leave at most u of it.
    Switch (plain residuals): within √u, or predicted to leave at most √u/4."""
    zero = like(length, 0.0)
    u = half_eps(length)
    cartesian = undamped and not cyl
    rate = length / (prev * prev) if cartesian and prev > zero else zero
    left = like(length, 4.0) * rate * length * length if rate > zero else scale
    root = np.sqrt(u) * scale
    at_rest = (
        dw
        and undamped
        and (length <= like(length, 8.0) * u * scale or (length <= root and left <= u * scale))
    )
    switch = not dw and undamped and (length <= root or left <= root / like(length, 4.0))
    return at_rest, switch, length if cartesian else zero


@inline_kernel
def _iterate(
    x: Any, E: Any, cyl: bool, hi: Any, lo: Any, r: Any, size: Any, w: Any, max_iter: int
) -> Any:
    """Damped Newton from x (overwritten with the last accepted point; about a line its low
    part, a double word, is left in the workspace's xl, w[15]), the station weights in
    w[18]. Returns (converged, Σwᵢρᵢ², iterations). Converged: in double words, the
    undamped step from a point where the Hessian (in the iteration's coordinates) is
    positive definite is within 8u of ‖x‖ + the stations' size — or, in Cartesian
    coordinates, within √u of it while quadratic convergence, measured on the last two
    undamped steps (C = s_k/s_(k−1)², taken 4 times), says the point it leads to is within
    u of it (C·s² ≤ u·scale): the step is taken, and the iteration that would only confirm
    it is saved. Cartesian iterations start with plain residuals (a fifth of the work)
    until their undamped step is below √u of that scale, or is predicted to leave less
    than a quarter of that, or PLAIN_STEPS have passed: the double words are needed only
    where the plain residuals' noise decides the step."""
    dh, dl, dist, rho, q, g, H, P, M, Md, b, step, xt, rrh, rrl, xl, xtl, _, wt = w
    for k in range(3):
        xl[k] = like(x[0], 0.0)
    for i in range(r.shape[0]):
        rrh[i], rrl[i] = two_square(r[i])
    zero = like(x[0], 0.0)
    floor = like(x[0], 1e-8)
    dw = cyl
    F, Fn = _evaluate(x, xl, hi, lo, r, (rrh, rrl), dh, dl, dist, rho, dw, wt)
    lam = zero
    prev = zero  # the last undamped Cartesian step's length (0: none)
    for it in range(max_iter):
        if not dw and it >= PLAIN_STEPS:
            dw = True
            F, Fn = _evaluate(x, xl, hi, lo, r, (rrh, rrl), dh, dl, dist, rho, dw, wt)
        scale = np.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]) + size
        # About the line the valley's curvature is ∂²f/∂t², far below the Cartesian λ_min
        # that the gradient's bound divides by (scale 0: always the double words).
        _derivatives(dh, dl, dist, rho, g, H, q, dw, zero if cyl else scale, wt)
        rad = _system(x, E, cyl, g, H, hi, dist, q, P, M, b, wt)
        if cyl and not (rad > zero):
            return False, F, it
        solved, lam = _damped_solve(M, b, lam, Md, step)
        if not solved:
            return False, F, it
        length = np.sqrt(step[0] * step[0] + step[1] * step[1] + step[2] * step[2])
        at_rest, switch, prev = _verdict(length, prev, lam == zero, cyl, dw, scale)
        if at_rest or switch:
            # At the resolution of x the step is taken without comparing Σρ², which
            # rounding decides that close (the Σρ² returned is the one before it); near
            # enough for the double words, it is taken and the residuals at its end
            # computed in them at once (a plain Σρ² would not compare with theirs).
            if _trial(x, xl, step, cyl, P, rad, xt, xtl):
                for k in range(3):
                    x[k], xl[k] = xt[k], xtl[k]
            if at_rest:
                return True, F, it + 1
            dw = True
            F, Fn = _evaluate(x, xl, hi, lo, r, (rrh, rrl), dh, dl, dist, rho, dw, wt)
            continue
        ok = _trial(x, xl, step, cyl, P, rad, xt, xtl)
        if ok:
            Ft, Ftn = _evaluate(xt, xtl, hi, lo, r, (rrh, rrl), dh, dl, dist, rho, dw, wt)
            # Within rounding of the minimum Σρ² cannot tell points apart: a step that
            # raises it by no more than its own rounding is taken.
            ok = Ft <= F + like(x[0], 4.0) * (Fn + Ftn)
            if ok:
                F, Fn = Ft, Ftn
        if ok:
            for k in range(3):
                x[k], xl[k] = xt[k], xtl[k]
            lam = lam / like(x[0], 10.0)
            if lam < floor:
                lam = zero
        else:
            lam = floor if lam < floor else lam * like(x[0], 10.0)
            F, Fn = _evaluate(x, xl, hi, lo, r, (rrh, rrl), dh, dl, dist, rho, dw, wt)
    return False, F, max_iter
