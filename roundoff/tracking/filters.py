"""Kalman filters over batches of tracks: a registry of couplings, and ``track``.

The state is position and velocity, x = (p, v) ∈ R⁶, with the white-acceleration
model: F = [[I, dt I], [0, I]], Q = q [[dt³/3 I, dt²/2 I], [dt²/2 I, dt I]].

Couplings:

- ``loose``: each epoch's three-station fix (a registered method, the first three
  anchors) is the measurement, H = [I 0], with the fix's covariance from Thomas & Ros
  (2005) Section IV, R = σ_r² J⁻¹ diag(rᵢ²) J⁻ᵀ at the fix
  (:func:`roundoff.metrics.propagation.range_covariance`); of the two mirror
  branches the one nearer the prediction is taken, and an epoch whose fix has a status
  (no answer, no real solution) or no positive definite R is not used.
- ``loose_debiased``: the same, with the fix's second-order range bias (the paper's
  formula, :func:`roundoff.metrics.propagation.range_bias`) subtracted first, as the
  paper asks of a tracking filter.
- ``ekf``: the ranges themselves, linearized once per epoch at the prediction x⁻
  (rows hᵢ = (p⁻ − aᵢ)ᵀ/‖p⁻ − aᵢ‖), taken one anchor at a time with the innovation
  zᵢ − ‖p⁻ − aᵢ‖ − hᵢ (x − x⁻): the same update as the batch EKF in exact arithmetic.
- ``ukf``: the ranges through the unscented transform (:mod:`roundoff.tracking.unscented`),
  in the forms conventional, symmetrized and sqrt (the square-root UKF).

The others run in any covariance form (:data:`roundoff.tracking.forms.FORMS`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.api import trilaterate
from roundoff.core import portable
from roundoff.core.dtypes import float_dtype
from roundoff.metrics.propagation import propagate
from roundoff.tracking import forms, linalg, unscented
from roundoff.tracking.model import (
    COUPLINGS,
    FAILED,
    NO_FIX,
    NOT_PD,
    TrackInputs,
    TrackResult,
    check_model,
    motion_model,
    shapes,
)

FloatArray = npt.NDArray[np.float64]
Array = npt.NDArray[np.floating[Any]]


def track(
    stations: Any,
    ranges: Any,
    x0: Any,
    p0: Any,
    *,
    dt: float,
    q: float,
    sigma: float,
    coupling: str = "ekf",
    form: str | None = None,
    method: str = "compensated",
    dtype: Any = "float64",
    compute_dtype: Any | None = None,
    engine: str = "numpy",
) -> TrackResult:
    """Run a Kalman filter over a batch of range tracks.

    Parameters
    ----------
    stations : array-like, shape (N, n, 3)
        Anchors per track (m), fixed along the track.
    ranges : array-like, shape (N, T, n)
        Measured ranges at steps 1..T (m).
    x0 : array-like, shape (N, 6)
        Initial estimate (m, m/s) at step 0.
    p0 : array-like, shape (6,) or (N, 6, 6)
        Its covariance (a diagonal, or full matrices).
    dt, q, sigma : float
        Step (s), acceleration noise intensity (m²/s³), range noise σ_r (m).
    coupling : str
        One of :data:`COUPLINGS`, or a user's filter: a name registered with
        :func:`roundoff.tracking.user.register_filter`, or ``package.module:function``
        (run on the rounded inputs, judged statistically: :mod:`roundoff.tracking.user`).
    form : str, optional
        One of :data:`roundoff.tracking.forms.FORMS` (default "ud"); a user's filter
        has its own ("own", the default then).
    method : str
        The three-station method of the loose couplings.
    dtype : float32 or float64
        Data dtype: stations, ranges and x0 are rounded to it.
    compute_dtype : float32 or float64, optional
        The filter's arithmetic (default ``dtype``; float32 data in float64 = mixed).
    engine : str
        "numpy" (vectorised over the tracks), or "compiled" for the ekf in the ud and
        sqrt forms (:mod:`roundoff.kernels.kalman`: the same bits, one track at a time).

    Returns
    -------
    TrackResult
    """
    if coupling not in COUPLINGS:
        from roundoff.tracking import user

        return user.track_user(
            coupling, stations, ranges, x0, p0, dt=dt, q=q, sigma=sigma, form=form,
            engine=engine, dtype=dtype, compute_dtype=compute_dtype,
        )  # fmt: skip
    form = "ud" if form is None else form
    if form not in forms.FORMS:
        raise ValueError(f"form must be one of {forms.FORMS}, got {form!r}")
    if engine not in ("numpy", "compiled"):
        raise ValueError(f"engine must be 'numpy' or 'compiled', got {engine!r}")
    if engine == "compiled" and (coupling != "ekf" or form not in ("ud", "sqrt")):
        raise ValueError("engine='compiled' runs the ekf in the ud and sqrt forms only")
    if coupling == "ukf" and form not in unscented.UKF_FORMS:
        raise ValueError(f"form {form!r} is not defined for the ukf: {unscented.UKF_FORMS}")
    check_model(dt, q, sigma)
    dt_ = float_dtype(dtype, argument="dtype")
    cdt = dt_ if compute_dtype is None else float_dtype(compute_dtype, argument="compute_dtype")
    st, rg, x, P0 = shapes(stations, ranges, x0, p0)
    st = st.astype(dt_)
    rg = rg.astype(dt_)
    F, Q = motion_model(dt, q, cdt)
    fs = forms.start(form, x.astype(dt_).astype(cdt), P0.astype(cdt))
    run = {"ekf": _ekf_compiled if engine == "compiled" else _ekf, "ukf": _ukf}.get(
        coupling, _loose
    )
    return run(fs, forms.model(F, Q), st, rg, sigma, coupling, method, dt_, cdt)


def _record(fs: forms.FormState, k: int, states: FloatArray, covs: FloatArray, flags: Any) -> None:
    states[:, k] = fs.x.astype(np.float64)
    covs[:, k] = forms.covariance(fs)
    flags[:, k] |= np.where(forms.positive_definite(fs), 0, NOT_PD).astype(np.uint8)
    flags[:, k] |= np.where(fs.failed, FAILED, 0).astype(np.uint8)


def _outputs(N: int, T: int) -> tuple[FloatArray, FloatArray, Any, FloatArray]:
    return (
        np.empty((N, T + 1, 6)),
        np.empty((N, T + 1, 6, 6)),
        np.zeros((N, T + 1), dtype=np.uint8),
        np.zeros((N, T + 1)),
    )


def _fixes(st: Array, rg: Array, sigma: float, method: str, debias: bool, dt_: Any) -> Any:
    """Both branches of every epoch's three-station fix (N, T, 2, 3), their covariances
    (N, T, 2, 3, 3) and whether each is usable (N, T, 2), all float64."""
    N, T, _ = rg.shape
    tri = np.broadcast_to(st[:, None, :3], (N, T, 3, 3))
    sol = trilaterate(tri, rg[..., :3], method=method, dtype=dt_)
    pts = np.stack([sol.upper, sol.lower], axis=2).astype(np.float64)
    ok = np.broadcast_to((np.asarray(sol.status) == 0)[..., None], (N, T, 2)).copy()
    stations64 = np.broadcast_to(tri[:, :, None].astype(np.float64), (N, T, 2, 3, 3))
    with np.errstate(all="ignore"):
        prop = propagate(stations64, np.where(ok[..., None], pts, 0.0))
        R = prop.covariance * (sigma * sigma)
        if debias:
            pts = pts - prop.bias_per_variance * (sigma * sigma)
    ok &= np.asarray(prop.status) == 0
    ok &= np.isfinite(R).all(axis=(3, 4)) & np.isfinite(pts).all(axis=3)
    return pts, R, ok


def _loose(
    fs: forms.FormState,
    m: forms.Model,
    st: Array,
    rg: Array,
    sigma: float,
    coupling: str,
    method: str,
    dt_: Any,
    cdt: Any,
) -> TrackResult:
    N, T, _ = rg.shape
    pts, Rs, ok = _fixes(st, rg, sigma, method, coupling == "loose_debiased", dt_)
    states, covs, flags, nis = _outputs(N, T)
    x0, P0 = fs.x.copy(), forms.covariance(fs).astype(cdt)
    z_in = np.zeros((N, T, 3), dtype=cdt)
    R_in = np.zeros((N, T, 3, 3), dtype=cdt)
    used = np.zeros((N, T), dtype=bool)
    _record(fs, 0, states, covs, flags)
    rows = np.arange(N)
    for k in range(T):
        forms.predict(fs, m)
        # The branch nearer the prediction (in the filter's dtype).
        pred = fs.x[:, :3].astype(np.float64)
        d2 = portable.total((pts[:, k] - pred[:, None, :]) ** 2, axis=-1)
        pick = np.where(ok[:, k, 1] & (~ok[:, k, 0] | (d2[:, 1] < d2[:, 0])), 1, 0)
        z = pts[rows, k, pick].astype(cdt)
        R = Rs[rows, k, pick].astype(cdt)
        L, pd = linalg.cholesky(R)
        have = ok[rows, k, pick] & pd
        z_in[:, k], R_in[:, k], used[:, k] = z, R, have
        # Whitened: z̃ = L⁻¹ z, H̃ = L⁻¹ [I 0], one scalar of unit variance at a time.
        Linv = _lower_inverse(L)
        zt = linalg.mv(Linv, z)
        for i in range(3):
            h = np.zeros((N, 6), dtype=cdt)
            h[:, :3] = Linv[:, i]
            nu = zt[:, i] - portable.total(h * fs.x, axis=-1)
            s = forms.update(fs, h, nu, np.ones(N, dtype=cdt), have).astype(np.float64)
            nis[:, k + 1] += np.where(have, nu.astype(np.float64) ** 2 / s, 0.0)
        flags[:, k + 1] |= np.where(have, 0, NO_FIX).astype(np.uint8)
        _record(fs, k + 1, states, covs, flags)
    inputs = TrackInputs(coupling, m.F, m.Q, x0, P0, z=z_in, R=R_in, used=used)
    return TrackResult(
        coupling, fs.form, dt_.name, np.dtype(cdt).name, states, covs, flags, nis, inputs
    )


def _lower_inverse(L: Array) -> Array:
    """L⁻¹ of lower-triangular 3 × 3 factors (N, 3, 3), by forward substitution."""
    m = L.shape[1]
    inv = np.zeros_like(L)
    with np.errstate(all="ignore"):
        for j in range(m):
            inv[:, j, j] = 1 / L[:, j, j]
            for i in range(j + 1, m):
                s = portable.total(L[:, i, j:i] * inv[:, j:i, j], axis=-1)
                inv[:, i, j] = -s / L[:, i, i]
    return inv


def _range_inputs(fs: forms.FormState, st: Array, rg: Array, sigma: float, cdt: Any) -> Any:
    """The start (x₀, P₀), anchors, ranges and σ_r² as the range filters take them, in
    the compute dtype."""
    x0, P0 = fs.x.copy(), forms.covariance(fs).astype(cdt)
    a = np.ascontiguousarray(st.astype(cdt))
    z_all = np.ascontiguousarray(rg.astype(cdt))
    r = np.asarray(sigma * sigma, dtype=np.float64).astype(cdt)
    return x0, P0, a, z_all, r


def _ekf(
    fs: forms.FormState,
    m: forms.Model,
    st: Array,
    rg: Array,
    sigma: float,
    coupling: str,
    method: str,
    dt_: Any,
    cdt: Any,
) -> TrackResult:
    N, T, n = rg.shape
    states, covs, flags, nis = _outputs(N, T)
    x0, P0, a, z_all, r = _range_inputs(fs, st, rg, sigma, cdt)
    rr = np.full(N, r, dtype=cdt)
    everyone = np.ones(N, dtype=bool)
    _record(fs, 0, states, covs, flags)
    with np.errstate(all="ignore"):
        for k in range(T):
            forms.predict(fs, m)
            xp = fs.x.copy()
            d = xp[:, None, :3] - a
            rho = portable.norm(d, axis=-1)
            for i in range(n):
                h = np.zeros((N, 6), dtype=cdt)
                h[:, :3] = d[:, i] / rho[:, i, None]
                nu = z_all[:, k, i] - rho[:, i] - portable.total(h * (fs.x - xp), axis=-1)
                s = forms.update(fs, h, nu, rr, everyone).astype(np.float64)
                nis[:, k + 1] += nu.astype(np.float64) ** 2 / s
            _record(fs, k + 1, states, covs, flags)
    inputs = TrackInputs("ekf", m.F, m.Q, x0, P0, stations=a, ranges=z_all, r=r)
    return TrackResult(
        "ekf", fs.form, dt_.name, np.dtype(cdt).name, states, covs, flags, nis, inputs
    )


def _ukf(
    fs: forms.FormState,
    m: forms.Model,
    st: Array,
    rg: Array,
    sigma: float,
    coupling: str,
    method: str,
    dt_: Any,
    cdt: Any,
) -> TrackResult:
    N, T, _ = rg.shape
    states, covs, flags, nis = _outputs(N, T)
    x0, P0, a, z_all, r = _range_inputs(fs, st, rg, sigma, cdt)
    _record(fs, 0, states, covs, flags)
    for k in range(T):
        forms.predict(fs, m)
        nis[:, k + 1] = unscented.update(fs, a, z_all[:, k], r[()])
        _record(fs, k + 1, states, covs, flags)
    w = unscented.weights(6, cdt)
    inputs = TrackInputs("ukf", m.F, m.Q, x0, P0, stations=a, ranges=z_all, r=r, ukf_weights=w)
    return TrackResult(
        "ukf", fs.form, dt_.name, np.dtype(cdt).name, states, covs, flags, nis, inputs
    )


def _ekf_compiled(
    fs: forms.FormState,
    m: forms.Model,
    st: Array,
    rg: Array,
    sigma: float,
    coupling: str,
    method: str,
    dt_: Any,
    cdt: Any,
) -> TrackResult:
    from roundoff.kernels import kalman

    N, T, _ = rg.shape
    states, covs, flags, nis = _outputs(N, T)
    x0, P0, a, z_all, r = _range_inputs(fs, st, rg, sigma, cdt)
    if fs.form == "ud":
        assert fs.U is not None and fs.D is not None
        form, QA, QD, A0, D0 = kalman.UD, m.Q_U, m.Q_D, fs.U, fs.D
    else:
        assert fs.S is not None
        form, QA, QD, A0, D0 = kalman.SQRT, m.Q_half, m.Q_D, fs.S, np.zeros_like(fs.x)
    kalman.ekf(
        form, m.F, QA, QD, a, z_all, r.reshape(1), np.ascontiguousarray(fs.x),
        np.ascontiguousarray(A0), np.ascontiguousarray(D0), states, covs, flags, nis,
    )  # fmt: skip
    inputs = TrackInputs("ekf", m.F, m.Q, x0, P0, stations=a, ranges=z_all, r=r)
    return TrackResult(
        "ekf", fs.form, dt_.name, np.dtype(cdt).name, states, covs, flags, nis, inputs
    )


def compile_kernels() -> None:
    """Compile (or load from the cache) the compiled EKF for float32 and float64."""
    st = np.array([[[0.0, 0.0, 3.0], [4.0, 0.0, 3.0], [0.0, 4.0, 3.0]]])
    x0 = np.array([[1.0, 1.0, 1.0, 0.0, 0.0, 0.0]])
    rg = np.sqrt(((x0[:, None, :3] - st) ** 2).sum(axis=2))[:, None, :]
    for dtype in ("float32", "float64"):
        track(st, rg, x0, np.ones(6), dt=0.1, q=0.01, sigma=0.1, dtype=dtype, engine="compiled")
