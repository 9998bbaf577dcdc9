"""The covariance forms of a Kalman filter: one state and one covariance (or its factor)
for a batch of tracks, a time update, and a scalar measurement update.

Every form computes, in exact arithmetic, the same recursion: x⁻ = F x, P⁻ = F P Fᵀ + Q;
for a scalar measurement z = h x + v, v ~ N(0, r): s = h P hᵀ + r, K = P hᵀ / s,
x⁺ = x + K (z − h x), P⁺ = P − K h P. They differ in what they carry and how they
round (Verhaegen & Van Dooren, IEEE TAC 31(10), 1986; Bierman 1977):

- ``conventional``: P, and P⁺ = P − K (h P);
- ``symmetrized``: the same, then P ← (P + Pᵀ)/2 after every update;
- ``joseph``: P⁺ = (I − K h) P (I − K h)ᵀ + r K Kᵀ;
- ``sqrt``: a lower-triangular S with P = S Sᵀ, the time update by Householder
  triangularization of the array [F S, Q^½], the measurement update by Givens
  rotations of the array [[√r, h S], [0, S]] (:func:`linalg.givens_update`);
- ``ud``: P = U D Uᵀ, Bierman's scalar update and Thornton's time update.

A vector measurement with covariance R is whitened first (R = L Lᵀ, z̃ = L⁻¹ z,
H̃ = L⁻¹ H) and taken as scalars of unit variance, in the filter's own dtype.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core import portable
from roundoff.tracking import linalg

Array = npt.NDArray[np.floating[Any]]

#: The forms, in the order the report shows them.
FORMS = ("conventional", "symmetrized", "joseph", "sqrt", "ud")


@dataclass
class FormState:
    """One form's state for N tracks: x (N, m) and its covariance's representation
    (``P`` for the three full forms, ``S`` for sqrt, ``U``/``D`` for ud), all in the
    filter's dtype; ``failed`` (N,) where an update could not be made (s ≤ 0, NaN)."""

    form: str
    x: Array
    P: Array | None = None
    S: Array | None = None
    U: Array | None = None
    D: Array | None = None
    failed: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))


def start(form: str, x0: Array, P0: Array) -> FormState:
    """The state of ``form`` at x0 (N, m) with covariance P0 (N, m, m), in their dtype.

    Parameters
    ----------
    form : str
        One of :data:`FORMS`.
    x0 : ndarray, shape (N, m)
    P0 : ndarray, shape (N, m, m)
        Symmetric positive definite.

    Returns
    -------
    FormState
    """
    if form not in FORMS:
        raise ValueError(f"form must be one of {FORMS}, got {form!r}")
    st = FormState(form, x0.copy(), failed=np.zeros(x0.shape[0], dtype=bool))
    if form == "sqrt":
        st.S = linalg.cholesky(P0)[0]
    elif form == "ud":
        st.U, st.D = linalg.ud_decompose(P0)
    else:
        st.P = P0.copy()
    return st


@dataclass(frozen=True)
class Model:
    """The time update's matrices in the filter's dtype: F (m, m), Q (m, m), and Q's
    factors (its lower Cholesky factor, and U_q, D_q with Q = U_q D_q U_qᵀ)."""

    F: Array
    Q: Array
    Q_half: Array
    Q_U: Array
    Q_D: Array


def model(F: Array, Q: Array) -> Model:
    """The time update of F and Q (in their dtype), with the factors the sqrt and ud
    forms use.

    Parameters
    ----------
    F, Q : ndarray, shape (m, m)

    Returns
    -------
    Model
    """
    half = linalg.cholesky(Q[None])[0][0]
    U, D = linalg.ud_decompose(Q[None])
    return Model(F, Q, half, U[0], D[0])


def predict(st: FormState, m: Model) -> None:
    """The time update, in place.

    Parameters
    ----------
    st : FormState
    m : Model
    """
    N = st.x.shape[0]
    with np.errstate(all="ignore"):
        st.x = linalg.mv(m.F, st.x)
        Ft = linalg.transpose(m.F)
        if st.form == "sqrt":
            assert st.S is not None
            A = np.concatenate([linalg.mm(m.F, st.S), np.broadcast_to(m.Q_half, st.S.shape)], 2)
            st.S = linalg.triangularize(A)
        elif st.form == "ud":
            assert st.U is not None and st.D is not None
            W = np.concatenate([linalg.mm(m.F, st.U), np.broadcast_to(m.Q_U, st.U.shape)], 2)
            Dw = np.concatenate([st.D, np.broadcast_to(m.Q_D, st.D.shape)], 1)
            st.U, st.D = linalg.thornton(W, Dw)
        else:
            assert st.P is not None
            P = linalg.mm(linalg.mm(m.F, st.P), np.broadcast_to(Ft, st.P.shape)) + m.Q
            st.P = (P + linalg.transpose(P)) / 2 if st.form == "symmetrized" else P
    _check(st, N)


def update(st: FormState, h: Array, nu: Array, r: Array, active: npt.NDArray[np.bool_]) -> Array:
    """One scalar measurement update, in place, for the tracks ``active``; returns the
    innovation variance s = h P hᵀ + r as the form computed it.

    Parameters
    ----------
    st : FormState
    h : ndarray, shape (N, m)
        The measurement row.
    nu : ndarray, shape (N,)
        The innovation z − h x (formed by the caller: the EKF's linearization).
    r : ndarray, shape (N,)
        The measurement variance (> 0).
    active : ndarray of bool, shape (N,)
        Tracks with a measurement now (the others are left as they are).

    Returns
    -------
    ndarray, shape (N,)
        s in the form's dtype (NaN or ≤ 0 where the update failed).
    """
    N = st.x.shape[0]
    with np.errstate(all="ignore"):
        if st.form == "sqrt":
            gain, s, new = _sqrt_update(st, h, r)
        elif st.form == "ud":
            gain, s, new = _ud_update(st, h, r)
        else:
            gain, s, new = _full_update(st, h, r)
        bad = ~(s > 0) & active
        go = active & ~bad & ~st.failed
        st.x = np.where(go[:, None], st.x + gain * nu[:, None], st.x)
        for name, value in new.items():
            old = getattr(st, name)
            mask = go.reshape((N,) + (1,) * (value.ndim - 1))
            setattr(st, name, np.where(mask, value, old))
        st.failed |= bad
    _check(st, N)
    return s


def _full_update(st: FormState, h: Array, r: Array) -> tuple[Array, Array, dict[str, Array]]:
    P = st.P
    assert P is not None
    Ph = linalg.mv(P, h)  # P hᵀ (P symmetric in exact arithmetic; its rows are read)
    s = portable.total(h * Ph, axis=-1) + r
    K = Ph / s[:, None]
    if st.form == "joseph":
        A = np.eye(P.shape[1], dtype=P.dtype) - K[:, :, None] * h[:, None, :]
        new = linalg.mm(linalg.mm(A, P), linalg.transpose(A))
        new = new + r[:, None, None] * (K[:, :, None] * K[:, None, :])
    else:
        hP = portable.total(h[:, :, None] * P, axis=1)  # h P
        new = P - K[:, :, None] * hP[:, None, :]
        if st.form == "symmetrized":
            new = (new + linalg.transpose(new)) / 2
    return K, s, {"P": new}


def _sqrt_update(st: FormState, h: Array, r: Array) -> tuple[Array, Array, dict[str, Array]]:
    S = st.S
    assert S is not None
    f = portable.total(h[:, :, None] * S, axis=1)  # h S
    root, g, new = linalg.givens_update(S, f, np.sqrt(r))
    return g / root[:, None], root * root, {"S": new}


def _ud_update(st: FormState, h: Array, r: Array) -> tuple[Array, Array, dict[str, Array]]:
    """Bierman's scalar update (Grewal & Andrews' arrangement)."""
    U, D = st.U, st.D
    assert U is not None and D is not None
    U, D = U.copy(), D.copy()
    m = U.shape[1]
    f = portable.total(U * h[:, :, None], axis=1)  # Uᵀ hᵀ
    b = D * f
    alpha = r.copy()
    gamma = 1 / alpha
    for j in range(m):
        beta = alpha
        alpha = alpha + f[:, j] * b[:, j]
        lam = -f[:, j] * gamma
        gamma = 1 / alpha
        D[:, j] = beta * gamma * D[:, j]
        for i in range(j):
            old = U[:, i, j].copy()
            U[:, i, j] = old + b[:, i] * lam
            b[:, i] = b[:, i] + b[:, j] * old
    return b * gamma[:, None], alpha, {"U": U, "D": D}


def _check(st: FormState, N: int) -> None:
    """A track whose state or covariance is no longer finite has failed; from then on it
    is NaN (a filter that stops answering loses every later step)."""
    parts = [st.x] + [a for a in (st.P, st.S, st.U, st.D) if a is not None]
    finite = np.ones(N, dtype=bool)
    for a in parts:
        finite &= np.isfinite(a.reshape(N, -1)).all(axis=1)
    st.failed |= ~finite
    if st.failed.any():
        st.x = np.where(st.failed[:, None], np.nan, st.x)


def covariance(st: FormState) -> npt.NDArray[np.float64]:
    """The covariance each track's form represents, read in float64 (N, m, m): P itself,
    S Sᵀ or U D Uᵀ formed in float64 from the factors.

    Parameters
    ----------
    st : FormState

    Returns
    -------
    ndarray, shape (N, m, m), float64
    """
    if st.form == "sqrt":
        assert st.S is not None
        S = st.S.astype(np.float64)
        P = linalg.mm(S, linalg.transpose(S))
    elif st.form == "ud":
        assert st.U is not None and st.D is not None
        P = linalg.ud_product(st.U, st.D)
    else:
        assert st.P is not None
        P = st.P.astype(np.float64)
    return np.where(st.failed[:, None, None], np.nan, P)


def positive_definite(st: FormState) -> npt.NDArray[np.bool_]:
    """Whether each track's covariance is positive definite as the form holds it: the
    Cholesky factorization of P in its dtype runs through; S has no zero on its
    diagonal; every D is > 0.

    Parameters
    ----------
    st : FormState

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    if st.form == "sqrt":
        assert st.S is not None
        ok = (np.diagonal(st.S, axis1=1, axis2=2) != 0).all(axis=1)
    elif st.form == "ud":
        assert st.D is not None
        ok = (st.D > 0).all(axis=1)
    else:
        assert st.P is not None
        ok = linalg.positive_definite(st.P)
    return ok & ~st.failed
