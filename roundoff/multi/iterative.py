"""Iterative least squares: Levenberg–Marquardt with the analytic Jacobian, and scipy.

``gauss_newton`` minimizes the range objective Σ(‖x − aᵢ‖ − rᵢ)² (or the squared
one) by Levenberg–Marquardt steps (JᵀJ + λ·diag JᵀJ) δ = −Jᵀρ with the analytic
Jacobian (rows (x − aᵢ)ᵀ/‖x − aᵢ‖, or 2(x − aᵢ)ᵀ), vectorised over the batch, in
coordinates centred on the stations, from the closed-form SR-LS minimizer(s) of
``eigen``; for coplanar stations both mirror starts are refined. ``scipy`` is the
peer baseline: ``scipy.optimize.least_squares`` (MINPACK's LM, analytic Jacobian) from
the linearized least-squares point, in the user's coordinates, one case at a time.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from roundoff.core import portable
from roundoff.core.contract import FloatArray
from roundoff.core.portable import solve
from roundoff.core.status import Status
from roundoff.kernels import eft
from roundoff.methods import minpack
from roundoff.multi._common import (
    COPLANAR,
    DEGENERATE,
    centred,
    orient,
    shape_flags,
)
from roundoff.multi.eigen import solve_eigen
from roundoff.multi.lowest import lowest_eigenvalue
from roundoff.multi.registry import MultiMethod, MultiOutput, register


def _const(like: FloatArray, value: float) -> Any:
    """A constant in the dtype of ``like``."""
    return like.dtype.type(value)


#: A step within this many times its own rounding noise ends the iteration.
NOISE_STEPS = 4.0
#: Levenberg–Marquardt iterations at most.
MAX_ITER = 500
_NOT_CONVERGED = int(Status.NOT_CONVERGED)
#: scipy's tolerances: the smallest it accepts, so that what is measured is MINPACK's
#: round-off, not a stopping rule (its default 1e-8 would stop about 1e-8 relative
#: short of the minimum on every case).
TOL = float(np.finfo(np.float64).eps)


def _range_residuals(x: FloatArray, a: FloatArray, r: FloatArray) -> Any:
    """‖x − aᵢ‖ − rᵢ in double-word arithmetic, rounded once.

    The plain difference of two rounded lengths carries an error of u·(‖x − aᵢ‖ + rᵢ):
    in a flat valley (nearly collinear stations) that noise in the gradient, divided by
    a λ_min of 1e-12, moved Newton's stopping point centimetres from the minimizer. Here
    x − aᵢ is exact (TwoSum), its squared length a double word, its square root and the
    difference with rᵢ double-word operations: the residual is off by about u·|ρᵢ| + u²·
    (‖x − aᵢ‖ + rᵢ), and the magnitude returned for the stop rule says so.
    """
    hi, lo = eft.two_sum(np.broadcast_to(x[:, None, :], a.shape), -a)
    # The squares of the three coordinates at once (elementwise: the same bits as one at
    # a time, in a third of the calls: this runs in every iteration), summed in order.
    p, e = eft.two_prod(hi, hi)
    sq_hi, sq_lo = eft.fast_two_sum(p, e + 2 * hi * lo)
    acc = eft.dw(np.zeros(a.shape[:2], dtype=a.dtype))
    for k in range(3):
        acc = eft.add(acc, (sq_hi[..., k], sq_lo[..., k]))
    dist = eft.sqrt(acc)
    res = eft.to_single(eft.sub(dist, eft.dw(r)))
    length = dist[0]
    eps = float(np.finfo(a.dtype).eps)
    # hi is x − aᵢ rounded (TwoSum's sum): the Jacobian's rows.
    return res, hi / length[..., None], np.abs(res) + _const(a, eps) * (length + r)


def _residuals(x: FloatArray, a: FloatArray, r: FloatArray, objective: str) -> Any:
    """Residuals ρ (N, n), Jacobian (N, n, 3), and the magnitudes of the terms each
    residual is the difference of (N, n): its rounding error is about u times that."""
    if objective == "range":
        return _range_residuals(x, a, r)
    d = x[:, None, :] - a
    d2 = (d * d).sum(axis=2)
    return d2 - r * r, 2 * d, d2 + r * r


def _curvature(
    x: FloatArray,
    a: FloatArray,
    r: FloatArray,
    res: FloatArray,
    J: FloatArray,
    objective: str,
    wt: FloatArray,
) -> FloatArray:
    """Σ wᵢρᵢ ∇²ρᵢ: what the full Hessian of ½Σwᵢρᵢ² adds to JᵀWJ (range: (I − uuᵀ)/dᵢ
    per residual, u = Jᵢ; squared: 2I)."""
    eye = np.eye(3, dtype=x.dtype)
    if objective == "range":
        dist = np.sqrt(((x[:, None, :] - a) ** 2).sum(axis=2))
        w = wt * res / dist
        return w.sum(axis=1)[:, None, None] * eye - _gram(J, w)
    return 2 * (wt * res).sum(axis=1)[:, None, None] * eye


def _gram(J: FloatArray, w: FloatArray | None = None) -> FloatArray:
    """Σₖ wₖ JₖJₖᵀ (N, 3, 3) over the rows k of J (N, n, 3), each entry a left-to-right
    sum (no BLAS, so it rounds alike on every machine)."""
    outer = J[:, :, :, None] * J[:, :, None, :]
    return portable.total(outer if w is None else w[:, :, None, None] * outer, axis=1)


def levenberg_marquardt(
    a: FloatArray,
    r: FloatArray,
    x: FloatArray,
    objective: str,
    newton: bool = False,
    max_iter: int = MAX_ITER,
    weights: FloatArray | None = None,
) -> tuple[FloatArray, np.ndarray]:
    """LM on Σwᵢρᵢ² from x over a batch; the points and where the iteration converged.

    Parameters
    ----------
    a : ndarray, shape (N, n, 3)
        Stations (centred, ideally).
    r : ndarray, shape (N, n)
    x : ndarray, shape (N, 3)
        Starts.
    objective : str
        "range" or "squared".
    newton : bool
        Use the full Hessian JᵀJ + Σρᵢ∇²ρᵢ instead of Gauss–Newton's JᵀJ (quadratic
        convergence where the residuals are large), damped the same way.
    max_iter : int
        Iterations at most (a case still moving then is not converged).
    weights : ndarray, shape (N, n), optional
        wᵢ > 0 (default all 1: each factor 1 is exact, so the same bits as unweighted).

    Returns
    -------
    x : ndarray, shape (N, 3)
    converged : ndarray of bool, shape (N,)
        A step was accepted, and the undamped step H⁻¹g from the point it left was
        below 8·u relative to ‖x‖ + the stations' size, or within NOISE_STEPS times the
        step the gradient's rounding alone causes, u·‖(Σ (mᵢ‖Jᵢ‖)²)^½‖ / λ_min(H), mᵢ
        the size of residual i's rounding error in units of u (range residuals are
        double-word, :func:`_range_residuals`): in an ill-conditioned direction such
        steps are rounding, not progress. A damped step never decides (it is small
        wherever the damping exceeds the curvature, whatever the distance left).
    """
    dt = a.dtype
    eps = np.finfo(dt).eps
    x = x.copy()
    size = np.sqrt((a * a).sum(axis=2).max(axis=1))
    lam = np.full(x.shape[0], 1e-3, dtype=dt)
    converged = np.zeros(x.shape[0], dtype=bool)
    W = np.ones_like(r) if weights is None else np.asarray(weights, dtype=dt)
    with np.errstate(all="ignore"):
        res, J, mag = _residuals(x, a, r, objective)
        cost = (W * res * res).sum(axis=1)
        active = np.flatnonzero(np.isfinite(x).all(axis=1))
        for _ in range(max_iter):
            if not active.size:
                break
            # Only the cases still iterating are computed (slow ones need hundreds).
            i = active
            Wi = W[i]
            JtJ = _gram(J[i], Wi)
            g = portable.total(J[i] * (Wi * res[i])[:, :, None], axis=1)
            H = JtJ + _curvature(x[i], a[i], r[i], res[i], J[i], objective, Wi) if newton else JtJ
            damp = H + lam[i, None, None] * (JtJ * np.eye(3, dtype=dt))
            step = -solve(damp, g)
            xn = x[i] + step
            res_n, J_n, mag_n = _residuals(xn, a[i], r[i], objective)
            cost_n = (Wi * res_n * res_n).sum(axis=1)
            # Within rounding of the minimum the cost cannot tell steps apart: a step
            # that does not raise it beyond its own rounding noise is taken.
            better = cost_n <= cost[i] + 16 * eps * (Wi * np.abs(res[i]) * mag[i]).sum(axis=1)
            # Converged: the undamped step from x (Newton's, or Gauss–Newton's) is at the
            # resolution of x, or within a few times the step that the rounding of the
            # gradient alone would cause. The undamped step, not the one taken: damping
            # λ·diag(JᵀJ) shrinks a step wherever it exceeds the curvature, which in a
            # flat valley (λ_min ≈ 1e-12, nearly collinear stations) it does at λ ≈ 1e-9
            # — a damped step there is small 0.6 m from the minimizer.
            scale = np.sqrt((x[i] * x[i]).sum(axis=1)) + size[i]
            g_noise = eps * np.sqrt(
                ((Wi * mag[i] * np.sqrt((J[i] * J[i]).sum(axis=2))) ** 2).sum(1)
            )
            ok = better & np.isfinite(xn).all(axis=1)
            plain = np.full(i.size, np.inf, dtype=dt)
            low = np.zeros(i.size, dtype=dt)
            if ok.any():
                newton_step = solve(H[ok], g[ok])
                plain[ok] = np.sqrt((newton_step * newton_step).sum(axis=1))
            resolved = plain <= 8 * eps * scale
            # λ_min only where it can decide (an accepted step not yet at x's resolution).
            need = ok & ~resolved
            if need.any():
                low[need] = lowest_eigenvalue(H[need])
            step_noise = np.where(low > 0, g_noise / low, 0)
            small = resolved | (plain <= NOISE_STEPS * step_noise)
            b = i[better]
            x[b], res[b], J[b] = xn[better], res_n[better], J_n[better]
            cost[b], mag[b] = cost_n[better], mag_n[better]
            lam[i] = np.clip(np.where(better, lam[i] / 10, lam[i] * 10), 1e-12, 1e12)
            done = ok & small
            converged[i[done]] = True
            active = i[~done & np.isfinite(step).all(axis=1)]
    return x, converged


def solve_gauss_newton(
    stations: FloatArray, ranges: FloatArray, objective: str, weights: FloatArray | None = None
) -> MultiOutput:
    """Levenberg–Marquardt, analytic Jacobian, from the SR-LS closed form.

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
    ranges : ndarray, shape (N, n)
    objective : str
        "range" (maximum likelihood under Gaussian range noise) or "squared".
    weights : ndarray, shape (N, n), optional
        Station weights of Σwᵢρᵢ² (default all 1); the SR-LS start is weighted too.

    Returns
    -------
    MultiOutput
        The start's COPLANAR_STATIONS / DEGENERATE_STATIONS, and NOT_CONVERGED where
        the iteration did not settle (its last point kept).
    """
    return _refine(stations, ranges, objective, newton=False, weights=weights)


def solve_newton(
    stations: FloatArray, ranges: FloatArray, objective: str, weights: FloatArray | None = None
) -> MultiOutput:
    """Damped Newton with the analytic Hessian, from the SR-LS closed form.

    Gauss–Newton drops Σρᵢ∇²ρᵢ from the Hessian; with noisy ranges (large residuals)
    that term is comparable to JᵀJ and Gauss–Newton converges slowly or not at all
    (measured on m_uwb_room, n = 8, σ_r = 1%: 4 of 200 cases still moving by 5e-7 m
    after 500 iterations). Newton keeps it and converges quadratically.

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
    ranges : ndarray, shape (N, n)
    objective : str
        "range" or "squared".
    weights : ndarray, shape (N, n), optional
        As for :func:`solve_gauss_newton`.

    Returns
    -------
    MultiOutput
        As :func:`solve_gauss_newton`.
    """
    return _refine(stations, ranges, objective, newton=True, weights=weights)


def _residual_functions(a: Any, r: Any, objective: str, w: Any) -> tuple[Any, Any]:
    """One case's residuals and Jacobian for scipy, scaled by √wᵢ where weighted."""
    if objective == "range":

        def fun(x: Any, a: Any = a, r: Any = r) -> Any:
            return np.sqrt(((x - a) ** 2).sum(axis=1)) - r

        def jac(x: Any, a: Any = a) -> Any:
            d = x - a
            return d / np.sqrt((d * d).sum(axis=1))[:, None]
    else:

        def fun(x: Any, a: Any = a, r: Any = r) -> Any:
            return ((x - a) ** 2).sum(axis=1) - r * r

        def jac(x: Any, a: Any = a) -> Any:
            return 2 * (x - a)

    if w is None:
        return fun, jac
    root = np.sqrt(w)
    return functools.partial(_scaled, fun, root), functools.partial(_scaled, jac, root)


def _scaled(f: Any, s: Any, x: Any) -> Any:
    """f(x) with residual i (or the Jacobian's row i) times sᵢ = √wᵢ."""
    out = f(x)
    return (s if out.ndim == 1 else s[:, None]) * out


def _refine(
    stations: FloatArray,
    ranges: FloatArray,
    objective: str,
    newton: bool,
    weights: FloatArray | None = None,
) -> MultiOutput:
    """The SR-LS start(s) refined by LM (or damped Newton), statuses merged (the
    solvers' docstrings say what comes out)."""
    start = solve_eigen(stations, ranges, "squared", weights)
    c, a = centred(stations)
    N = stations.shape[0]
    coplanar, _, normal = shape_flags(a)
    # On the plane of coplanar stations the out-of-plane gradient is exactly zero: a
    # start there could never leave it, even where the plane is a saddle. Starting just
    # off it on both sides finds the mirror minimizers (or comes back to the plane).
    size = np.sqrt((a * a).sum(axis=2).max(axis=1))
    lift = np.where(coplanar, size * _const(a, 1e-3), 0)[:, None] * normal
    first = start.upper - c + lift
    # The second start, for coplanar stations only: the mirror branch. (Starting also
    # from the mirror image elsewhere and keeping the lower cost was measured and
    # dropped: with anchors spanning little height the mirror minimum is sometimes
    # the lower one and a metre off — m_noise, n = 6, σ_r = 0.1%: RMSE/CRB 1.60 against
    # 0.89 from the SR-LS start alone.)
    second = start.lower - c - lift
    two = np.flatnonzero(coplanar)
    x, ok = levenberg_marquardt(
        np.concatenate([a, a[two]]),
        np.concatenate([ranges, ranges[two]]),
        np.concatenate([first, second[two]]),
        objective,
        newton,
        weights=None if weights is None else np.concatenate([weights, weights[two]]),
    )
    x1, ok1 = x[:N], ok[:N]
    x2, ok2 = x1.copy(), ok1.copy()
    x2[two], ok2[two] = x[N:], ok[N:]
    status = start.status | np.where(ok1 & ok2, 0, _NOT_CONVERGED).astype(np.uint8)
    status = np.where(np.isnan(start.upper).any(axis=1), start.status, status)
    upper, lower = orient(x1, x2, stations, normal)
    upper = np.where(coplanar[:, None], upper, x1)
    lower = np.where(coplanar[:, None], lower, x1)
    return MultiOutput(upper + c, lower + c, status.astype(np.uint8))


def solve_scipy(
    stations: FloatArray, ranges: FloatArray, objective: str, weights: FloatArray | None = None
) -> MultiOutput:
    """``scipy.optimize.least_squares`` per case, as a user would set it up.

    MINPACK's Levenberg–Marquardt (``method="lm"``; run by
    :func:`roundoff.methods.minpack.lm`, the same iterates) with the analytic Jacobian, from
    the linearized least-squares point (``linear_centred``), or, where that has no
    answer (coplanar stations), from the centroid lifted off the stations' plane by
    their RMS range. ``method="lm"`` rather than the default ``"trf"``: trf solves its
    subproblems by LAPACK's SVD, whose last bits follow the BLAS kernel, and MINPACK
    calls no BLAS, so the peer's rows are the same on every machine of one scipy build.

    Parameters
    ----------
    stations : ndarray, shape (N, n, 3)
        float64 (scipy computes in float64).
    ranges : ndarray, shape (N, n)
    objective : str
        "range" or "squared".
    weights : ndarray, shape (N, n), optional
        Station weights: residuals and Jacobian rows scaled by √wᵢ, as a user would.

    Returns
    -------
    MultiOutput
        NOT_CONVERGED where scipy reports no success, INVALID_INPUT (NaN) where it
        raised: one case's failure never fails the batch. As the other solvers:
        DEGENERATE_STATIONS (no answer) for collinear stations, COPLANAR_STATIONS with
        its point and that point's mirror in their plane for coplanar ones.
    """
    try:
        import scipy.optimize  # noqa: F401
    except ImportError as exc:  # scipy is the `report` extra, not a core dependency
        raise RuntimeError("method 'scipy' needs scipy: pip install 'roundoff[report]'") from exc
    from roundoff.multi.linear import solve_linear_centred

    N = stations.shape[0]
    out = np.full((N, 3), np.nan)
    status = np.zeros(N, dtype=np.uint8)
    c, a_c = centred(stations)
    coplanar, collinear, normal = shape_flags(a_c)
    with np.errstate(all="ignore"):
        rms = np.sqrt((ranges * ranges).mean(axis=1))
        start = solve_linear_centred(stations, ranges, "linear_centred").upper
        lifted = c + rms[:, None] * normal
        linearized = np.asarray(np.isfinite(start).all(axis=1))
        start = np.where(linearized[:, None], start, lifted)
    for i in range(N):
        fun, jac = _residual_functions(
            stations[i], ranges[i], objective, None if weights is None else weights[i]
        )
        if not np.isfinite(start[i]).all():
            status[i] = int(Status.INVALID_INPUT)
            continue
        try:
            with np.errstate(all="ignore"):
                x, success = minpack.lm(fun, jac, start[i], ftol=TOL, xtol=TOL, gtol=TOL)
        except (ValueError, FloatingPointError):
            status[i] = int(Status.INVALID_INPUT)
            continue
        out[i] = x
        if not success or not np.isfinite(x).all():
            status[i] = _NOT_CONVERGED
    # The shapes every other solver flags: collinear stations leave a circle of minima (no
    # answer), coplanar ones a mirror pair (its point and its reflection in their plane).
    with np.errstate(invalid="ignore"):
        mirror = out - 2 * ((out - c) * normal).sum(axis=1)[:, None] * normal
    up, lo = orient(out, mirror, stations, normal)
    upper = np.where(coplanar[:, None], up, out)
    lower = np.where(coplanar[:, None], lo, out)
    upper[collinear], lower[collinear] = np.nan, np.nan
    status |= np.where(coplanar, COPLANAR, 0).astype(np.uint8)
    status |= np.where(collinear, DEGENERATE, 0).astype(np.uint8)
    return MultiOutput(upper, lower, status)


register(
    MultiMethod(
        "gauss_newton",
        solve_gauss_newton,
        "Levenberg–Marquardt, analytic Jacobian, centred, from the SR-LS closed form",
        ("range", "squared"),
        iterative=True,
        weighted=True,
    )
)
register(
    MultiMethod(
        "newton",
        solve_newton,
        "damped Newton, analytic Hessian, centred, from the SR-LS closed form",
        ("range", "squared"),
        iterative=True,
        weighted=True,
    )
)
register(
    MultiMethod(
        "scipy",
        solve_scipy,
        "scipy.optimize.least_squares (MINPACK LM, analytic Jacobian) from the linearized point",
        ("range", "squared"),
        compute_dtypes=("float64",),
        per_row=True,
        iterative=True,
        weighted=True,
    )
)
