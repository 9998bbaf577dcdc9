"""The EKF on ranges in the UD and square-root forms, compiled: one track at a time.

The same operations in the same order as the numpy forms (:mod:`roundoff.tracking.forms`
``ud`` and ``sqrt`` with :func:`roundoff.tracking.filters.track`'s ``ekf`` coupling):
every sum left to right; Thornton's weighted Gram–Schmidt and Bierman's scalar update
(ud), or Householder triangularization of the array [F S, Q^½] and Givens rotations
of [[√r, h S], [0, S]] (sqrt); each anchor at the epoch's one linearization. So its
states, covariances, flags and normalized innovations are the numpy form's bit for bit
(tests/test_tracking.py), at the speed of compiled scalar code.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.kernels.jit import inline_kernel, kernel, like

#: The flags of a step (the values of roundoff.tracking.filters' NOT_PD and FAILED).
NOT_PD = 2
FAILED = 4
#: The forms, as the kernel's ``form`` argument.
UD, SQRT = 0, 1


@inline_kernel
def _triangularize(M: Any, m: int, out: Any, v: Any, w: Any) -> None:
    """Lower L (m × m, positive diagonal) with L Lᵀ = M Mᵀ for M (m × k), overwriting M:
    :func:`roundoff.tracking.linalg.triangularize`'s reflections, operation for
    operation (v, w buffers of at least k and m)."""
    k = M.shape[1]
    one = like(M[0, 0], 1.0)
    zero = like(M[0, 0], 0.0)
    for j in range(m):
        tail = zero
        if j + 1 < k:
            tail = M[j, j + 1] * M[j, j + 1]
            for q in range(j + 2, k):
                tail = tail + M[j, q] * M[j, q]
        x0 = M[j, j]
        norm = np.sqrt(x0 * x0 + tail)
        sign = -one if x0 < 0 else one
        alpha = -sign * norm
        for q in range(j + 1, k):
            v[q] = M[j, q]
        v0 = x0 - alpha
        v[j] = v0
        vv = v0 * v0 + tail
        scale = (one + one) / vv if vv > 0 else zero
        for i in range(j, m):
            t = zero
            if j + 1 < k:
                t = M[i, j + 1] * v[j + 1]
                for q in range(j + 2, k):
                    t = t + M[i, q] * v[q]
            w[i] = t + M[i, j] * v0
        for i in range(j, m):
            sw = scale * w[i]
            for q in range(j, k):
                M[i, q] = M[i, q] - sw * v[q]
    for i in range(m):
        for j in range(m):
            out[i, j] = M[i, j] if j <= i else zero
    for j in range(m):
        if out[j, j] < 0:
            for i in range(m):
                out[i, j] = out[i, j] * -one


@inline_kernel
def _predict_state(F: Any, x: Any, xn: Any) -> None:
    m = x.shape[0]
    for i in range(m):
        s = F[i, 0] * x[0]
        for k in range(1, m):
            s = s + F[i, k] * x[k]
        xn[i] = s
    for i in range(m):
        x[i] = xn[i]


@inline_kernel
def _times_beside(F: Any, A: Any, B: Any, W: Any) -> None:
    """W = [F A, B] (each product a left-to-right sum)."""
    m = A.shape[0]
    for i in range(m):
        for j in range(m):
            s = F[i, 0] * A[0, j]
            for k in range(1, m):
                s = s + F[i, k] * A[k, j]
            W[i, j] = s
            W[i, m + j] = B[i, j]


@inline_kernel
def _predict_sqrt(F: Any, Qh: Any, x: Any, S: Any, W: Any, v: Any, w: Any) -> None:
    """x ← F x; S ← the triangularized [F S, Q^½], in place (v, w buffers of 2m)."""
    m = x.shape[0]
    _predict_state(F, x, w)
    _times_beside(F, S, Qh, W)
    _triangularize(W, m, S, v, w)


@inline_kernel
def _sqrt_update(S: Any, h: Any, r: Any, g: Any, f: Any) -> Any:
    """:func:`roundoff.tracking.linalg.givens_update` of S in place, with f = h S: K √s
    into g; returns √s."""
    m = S.shape[0]
    one = like(r, 1.0)
    for j in range(m):
        t = h[0] * S[0, j]
        for i in range(1, m):
            t = t + h[i] * S[i, j]
        f[j] = t
        g[j] = 0
    a = np.sqrt(r)
    for j in range(m - 1, -1, -1):
        b = f[j]
        rho = np.sqrt(a * a + b * b)
        c = a / rho
        s = b / rho
        for i in range(j, m):
            gi = g[i]
            si = S[i, j]
            g[i] = c * gi + s * si
            S[i, j] = c * si - s * gi
        a = rho
    for j in range(m):
        if S[j, j] < 0:
            for i in range(m):
                S[i, j] = S[i, j] * -one
    return a


@inline_kernel
def _predict(F: Any, QU: Any, QD: Any, x: Any, U: Any, D: Any, W: Any, Dw: Any, c: Any) -> None:
    """x ← F x; U, D ← Thornton's MWGS of W = [F U, U_q], Dw = [D, D_q], in place (c a
    buffer of 2m)."""
    m = x.shape[0]
    _predict_state(F, x, c)
    _times_beside(F, U, QU, W)
    for j in range(m):
        Dw[j] = D[j]
        Dw[m + j] = QD[j]
    U[:, :] = 0
    for k in range(m - 1, -1, -1):
        for q in range(2 * m):
            c[q] = W[k, q] * Dw[q]
        s = W[k, 0] * c[0]
        for q in range(1, 2 * m):
            s = s + W[k, q] * c[q]
        D[k] = s
        dk = s if s > 0 else like(s, np.nan)
        for q in range(2 * m):
            c[q] = c[q] / dk
        U[k, k] = 1
        for j in range(k):
            u = W[j, 0] * c[0]
            for q in range(1, 2 * m):
                u = u + W[j, q] * c[q]
            U[j, k] = u
            for q in range(2 * m):
                W[j, q] = W[j, q] - u * W[k, q]


@inline_kernel
def _bierman(U: Any, D: Any, h: Any, r: Any, b: Any, f: Any) -> Any:
    """Bierman's scalar update of U, D in place; the unnormalized gain in b; returns
    (γ = 1/α, α = h P hᵀ + r)."""
    m = D.shape[0]
    for j in range(m):
        s = U[0, j] * h[0]
        for i in range(1, m):
            s = s + U[i, j] * h[i]
        f[j] = s
        b[j] = D[j] * s
    one = like(r, 1.0)
    alpha = r
    gamma = one / alpha
    for j in range(m):
        beta = alpha
        alpha = alpha + f[j] * b[j]
        lam = -f[j] * gamma
        gamma = one / alpha
        D[j] = beta * gamma * D[j]
        for i in range(j):
            old = U[i, j]
            U[i, j] = old + b[i] * lam
            b[i] = b[i] + b[j] * old
    return gamma, alpha


@inline_kernel
def _finite(x: Any, U: Any, D: Any) -> bool:
    m = x.shape[0]
    for i in range(m):
        if not np.isfinite(x[i]) or not np.isfinite(D[i]):
            return False
        for j in range(m):
            if not np.isfinite(U[i, j]):
                return False
    return True


@inline_kernel
def _record(
    form: int, x: Any, U: Any, D: Any, failed: bool, states: Any, covs: Any, flags: Any
) -> None:
    """One step's outputs: the state, U D Uᵀ (or S Sᵀ) in float64, the flags."""
    m = x.shape[0]
    if failed:
        states[:] = np.nan
        covs[:, :] = np.nan
        flags[0] |= NOT_PD | FAILED
        return
    pd = True
    for i in range(m):
        states[i] = np.float64(x[i])
        pd = pd and (D[i] > 0 if form == UD else U[i, i] != 0)
    for i in range(m):
        for j in range(m):
            if form == UD:
                s = (np.float64(U[i, 0]) * np.float64(D[0])) * np.float64(U[j, 0])
                for k in range(1, m):
                    s = s + (np.float64(U[i, k]) * np.float64(D[k])) * np.float64(U[j, k])
            else:
                s = np.float64(U[i, 0]) * np.float64(U[j, 0])
                for k in range(1, m):
                    s = s + np.float64(U[i, k]) * np.float64(U[j, k])
            covs[i, j] = s
    if not pd:
        flags[0] |= NOT_PD


@kernel
def ekf(
    form: int,
    F: Any,
    QA: Any,
    QD: Any,
    a: Any,
    z: Any,
    r: Any,
    x0: Any,
    A0: Any,
    D0: Any,
    states: Any,
    covs: Any,
    flags: Any,
    nis: Any,
) -> None:
    """Every track's EKF run in the form :data:`UD` or :data:`SQRT`, into the outputs.

    It is long because one loop holds both forms' steps and the epoch's linearization
    in the numpy forms' order, where a test compares the two bit for bit.

    Parameters
    ----------
    form : int
        :data:`UD` or :data:`SQRT`.
    F : ndarray, shape (m, m)
        The motion, in the filter's dtype.
    QA, QD : ndarray, shapes (m, m), (m,)
        Q's factors: U_q and D_q (ud), or Q^½ and unused (sqrt).
    a : ndarray, shape (N, n, 3)
        Anchors.
    z : ndarray, shape (N, T, n)
        The ranges.
    r : ndarray, shape (1,)
        The range variance.
    x0, A0, D0 : ndarray, shapes (N, m), (N, m, m), (N, m)
        The start: U and D (ud), or S and unused (sqrt).
    states, covs, flags, nis : ndarray
        Written: (N, T + 1, m) and (N, T + 1, m, m) float64, (N, T + 1) uint8 (zeroed
        by the caller), (N, T + 1) float64 (zeroed).
    """
    N, T, n = z.shape
    m = x0.shape[1]
    rr = r[0]
    W = np.empty((m, 2 * m), dtype=x0.dtype)
    Dw = np.empty(2 * m, dtype=x0.dtype)
    h = np.zeros(m, dtype=x0.dtype)
    b = np.empty(m, dtype=x0.dtype)
    f = np.empty(m, dtype=x0.dtype)
    d = np.empty(3, dtype=x0.dtype)
    c = np.empty(2 * m, dtype=x0.dtype)
    Un = np.empty((m, m), dtype=x0.dtype)
    Dn = np.empty(m, dtype=x0.dtype)
    hv = np.empty(2 * m + 1, dtype=x0.dtype)
    hw = np.empty(2 * m + 1, dtype=x0.dtype)
    # Every buffer once, outside the loops: an allocation a step cost a quarter of the
    # square-root form's time.
    x = np.empty(m, dtype=x0.dtype)
    xp = np.empty(m, dtype=x0.dtype)
    U = np.empty((m, m), dtype=x0.dtype)
    D = np.empty(m, dtype=x0.dtype)
    one = like(rr, 1.0)
    for t in range(N):
        x[:] = x0[t]
        U[:, :] = A0[t]
        D[:] = D0[t]
        # As the numpy form: a start that is not finite fails at the first time update.
        failed = False
        _record(form, x, U, D, failed, states[t, 0], covs[t, 0], flags[t, 0:1])
        for k in range(T):
            if not failed:
                if form == UD:
                    _predict(F, QA, QD, x, U, D, W, Dw, c)
                else:
                    _predict_sqrt(F, QA, x, U, W, hv, hw)
                failed = not _finite(x, U, D)
            xp[:] = x
            for i in range(n):
                if failed:
                    nis[t, k + 1] = np.nan
                    continue
                for j in range(3):
                    d[j] = xp[j] - a[t, i, j]
                rho = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
                for j in range(3):
                    h[j] = d[j] / rho
                corr = h[0] * (x[0] - xp[0])
                for j in range(1, m):
                    corr = corr + h[j] * (x[j] - xp[j])
                nu = z[t, k, i] - rho - corr
                Un[:, :] = U
                if form == UD:
                    Dn[:] = D
                    gamma, s = _bierman(Un, Dn, h, rr, b, f)
                else:
                    root = _sqrt_update(Un, h, rr, hv, f)
                    for j in range(m):
                        b[j] = hv[j] / root
                    s = root * root
                    gamma = one
                nu64 = np.float64(nu)
                nis[t, k + 1] += nu64 * nu64 / np.float64(s)
                if not s > 0:
                    failed = True
                    continue
                for j in range(m):
                    x[j] = x[j] + b[j] * gamma * nu
                U[:, :] = Un
                if form == UD:
                    D[:] = Dn
                failed = not _finite(x, U, D)
            _record(
                form, x, U, D, failed, states[t, k + 1], covs[t, k + 1], flags[t, k + 1 : k + 2]
            )
