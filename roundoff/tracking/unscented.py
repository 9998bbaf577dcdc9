"""The unscented Kalman filter's range update, and its square-root form.

Sigma points χ₀ = x, χ±ᵢ = x ± √(n + λ) Lᵢ (Lᵢ the columns of the lower Cholesky
factor of P, n = 6) with the scaled set of van der Merwe, α = 1, β = 2, κ = 0: λ = 0,
mean weights W₀ = 0, Wᵢ = 1/(2n), covariance weights W₀ᶜ = 2, Wᵢᶜ = 1/(2n), every one
positive. The ranges of every sigma point give ẑ = Σ Wᵢ h(χᵢ),
P_zz = Σ Wᵢᶜ (h(χᵢ) − ẑ)(…)ᵀ + σ_r² I, P_xz = Σ Wᵢᶜ (χᵢ − x)(h(χᵢ) − ẑ)ᵀ, K = P_xz P_zz⁻¹,
x⁺ = x + K (z − ẑ), P⁺ = P − K P_zz Kᵀ.

The motion model is linear, so its unscented transform is exactly F P Fᵀ + Q: the time
update is the Kalman filter's (:func:`roundoff.tracking.forms.predict`).

Forms: ``conventional`` and ``symmetrized`` carry P (the Cholesky factorization of
the sigma points fails where P is not positive definite: the filter stops there, as
FilterPy's does with a LinAlgError); ``sqrt`` is the square-root UKF (van der Merwe &
Wan 2001): S_zz by triangularizing the weighted deviations and σ_r I, and S⁺ by n_z
rank-one Cholesky downdates of S by the columns of K S_zz, each of which fails where
the downdated matrix is not positive definite.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core import portable
from roundoff.tracking import linalg
from roundoff.tracking.forms import FormState

Array = npt.NDArray[np.floating[Any]]

#: The forms the UKF is defined in.
UKF_FORMS = ("conventional", "symmetrized", "sqrt")
#: Scaled sigma points: α, β, κ.
ALPHA, BETA, KAPPA = 1.0, 2.0, 0.0


def weights(n: int, dtype: Any) -> tuple[Array, Array, Any]:
    """Mean and covariance weights (2n + 1,) and the spread √(n + λ), in ``dtype``.

    Parameters
    ----------
    n : int
        State dimension.
    dtype : float32 or float64

    Returns
    -------
    wm, wc : ndarray, shape (2n + 1,)
    spread : scalar of ``dtype``
    """
    lam = ALPHA * ALPHA * (n + KAPPA) - n
    wm = np.full(2 * n + 1, 1.0 / (2 * (n + lam)))
    wc = wm.copy()
    wm[0] = lam / (n + lam)
    wc[0] = wm[0] + (1 - ALPHA * ALPHA + BETA)
    dt = np.dtype(dtype)
    return wm.astype(dt), wc.astype(dt), np.sqrt(dt.type(n + lam))


def sigma_points(x: Array, L: Array, spread: Any) -> Array:
    """(N, 2n + 1, n): x, x + spread·Lᵢ, x − spread·Lᵢ.

    Parameters
    ----------
    x : ndarray, shape (N, n)
    L : ndarray, shape (N, n, n)
        Lower factor of P.
    spread : scalar

    Returns
    -------
    ndarray, shape (N, 2n + 1, n)
    """
    cols = spread * linalg.transpose(L)  # row i: spread · Lᵢ
    return np.concatenate([x[:, None, :], x[:, None, :] + cols, x[:, None, :] - cols], axis=1)


def _ranges(chi: Array, a: Array) -> Array:
    """(N, 2n + 1, n_z): each sigma point's distance to each anchor."""
    return portable.norm(chi[:, :, None, :3] - a[:, None, :, :], axis=-1)


def update(st: FormState, a: Array, z: Array, r: Any) -> Array:
    """One UKF update with the ranges to every anchor, in place; returns the NIS.

    Parameters
    ----------
    st : FormState
        Of a form in :data:`UKF_FORMS`.
    a : ndarray, shape (N, n_z, 3)
        Anchors.
    z : ndarray, shape (N, n_z)
        Measured ranges.
    r : scalar
        σ_r² in the state's dtype.

    Returns
    -------
    ndarray, shape (N,), float64
        (z − ẑ)ᵀ P_zz⁻¹ (z − ẑ), NaN where the update failed.
    """
    N, n = st.x.shape
    dt = st.x.dtype
    wm, wc, spread = weights(n, dt)
    with np.errstate(all="ignore"):
        if st.form == "sqrt":
            assert st.S is not None
            L = st.S
            ok = np.asarray((np.diagonal(L, axis1=1, axis2=2) > 0).all(axis=1), dtype=bool)
        else:
            assert st.P is not None
            L, ok = linalg.cholesky(st.P)
        chi = sigma_points(st.x, np.where(ok[:, None, None], L, 0), spread)
        Z = _ranges(chi, a)
        zhat = portable.total(wm[None, :, None] * Z, axis=1)
        dZ = Z - zhat[:, None, :]
        dX = chi - st.x[:, None, :]
        Pxz = portable.total(
            wc[None, :, None, None] * (dX[..., :, None] * dZ[..., None, :]), axis=1
        )
        nz = z.shape[1]
        if st.form == "sqrt":
            root = np.sqrt(wc)
            pre = linalg.transpose(root[None, :, None] * dZ)  # (N, n_z, 2n + 1)
            noise = np.broadcast_to(np.sqrt(r) * np.eye(nz, dtype=dt), (N, nz, nz))
            Szz = linalg.triangularize(np.concatenate([pre, noise], axis=2))
            Pzz = linalg.mm(Szz, linalg.transpose(Szz))
        else:
            Pzz = portable.total(
                wc[None, :, None, None] * (dZ[..., :, None] * dZ[..., None, :]), axis=1
            )
            Pzz = Pzz + r * np.eye(nz, dtype=dt)
        # K = P_xz P_zz⁻¹: the rows of Kᵀ solve P_zz Kᵀ = P_xzᵀ (P_zz symmetric).
        Kt = np.stack([portable.solve(Pzz, Pxz[:, i, :]) for i in range(n)], axis=2)
        K = linalg.transpose(Kt)
        nu = z - zhat
        nis = portable.total(nu * portable.solve(Pzz, nu), axis=-1).astype(np.float64)
        x_new = st.x + linalg.mv(K, nu)
        if st.form == "sqrt":
            U = linalg.mm(K, Szz)
            S_new, down_ok = L, np.ones(N, dtype=bool)
            for j in range(nz):
                S_new, good = downdate(S_new, U[:, :, j])
                down_ok &= good
            ok &= down_ok
            new = {"S": S_new}
        else:
            assert st.P is not None
            P_new = st.P - linalg.mm(linalg.mm(K, Pzz), Kt)
            if st.form == "symmetrized":
                P_new = (P_new + linalg.transpose(P_new)) / 2
            new = {"P": P_new}
        _commit(st, ok, x_new, new)
    return np.where(st.failed, np.nan, nis)


def _commit(st: FormState, ok: npt.NDArray[np.bool_], x_new: Array, new: dict[str, Array]) -> None:
    """Take the update where it succeeded; a failed or non-finite track stops (NaN)."""
    N = st.x.shape[0]
    go = ok & ~st.failed
    st.x = np.where(go[:, None], x_new, st.x)
    for name, value in new.items():
        setattr(st, name, np.where(go[:, None, None], value, getattr(st, name)))
    st.failed |= ~ok
    finite = np.isfinite(st.x).all(axis=1)
    for value in new.values():
        finite &= np.isfinite(value.reshape(N, -1)).all(axis=1)
    st.failed |= ~finite
    st.x = np.where(st.failed[:, None], np.nan, st.x)


def downdate(L: Array, v: Array) -> tuple[Array, npt.NDArray[np.bool_]]:
    """The lower Cholesky factor of L Lᵀ − v vᵀ, and where it exists.

    Parameters
    ----------
    L : ndarray, shape (N, n, n)
        Lower-triangular, positive diagonal.
    v : ndarray, shape (N, n)

    Returns
    -------
    L_new : ndarray, shape (N, n, n)
    ok : ndarray of bool, shape (N,)
        False where some pivot L_kk² − v_k² is not positive (the rank-one downdate
        fails; that track's factor is then not meaningful).
    """
    L = np.array(L, copy=True)
    v = np.array(v, copy=True)
    n = L.shape[1]
    ok = np.ones(L.shape[0], dtype=bool)
    with np.errstate(all="ignore"):
        for k in range(n):
            lkk = L[:, k, k]
            r2 = lkk * lkk - v[:, k] * v[:, k]
            ok &= r2 > 0
            r = np.sqrt(np.where(r2 > 0, r2, np.nan))
            c = r / lkk
            s = v[:, k] / lkk
            L[:, k, k] = r
            below = (L[:, k + 1 :, k] - s[:, None] * v[:, k + 1 :]) / c[:, None]
            v[:, k + 1 :] = c[:, None] * v[:, k + 1 :] - s[:, None] * below
            L[:, k + 1 :, k] = below
    return L, ok
