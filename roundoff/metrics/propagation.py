"""How measurement errors propagate through trilateration (Thomas & Ros 2005, Section IV).

Error model: every station coordinate carries an independent zero-mean error
of variance σ_p², every range one of variance σ_r².

Differentiating the sphere equations |p4 - p_i|² = r_i² gives J dp4 = c with
J's rows (p4 - p_i)ᵀ and c_i = (p4 - p_i)·dp_i + r_i dr_i. Hence, to first
order, both error sources have the same shape:

    Cov_stations = σ_p² J⁻¹ diag(r_i²) J⁻ᵀ,   Cov_ranges = σ_r² J⁻¹ diag(r_i²) J⁻ᵀ,

and in lengths, areas and volumes (J⁻¹'s columns are (p4-p_j)×(p4-p_k)/det J,
|(p4-p_j)×(p4-p_k)| = 2 A_i the area of the face through p4 opposite p_i,
det J = ±6 V):

    Cov = σ² Σ_i (r_i A_i / 3V)² n_i n_iᵀ,   σ_p4 / σ = sqrt(Σ_i r_i² A_i²) / (3V),

n_i the unit normal of face i. Second order in the ranges: J ∂²p4/∂r_i² =
e_i - |∂p4/∂r_i|² (1, 1, 1)ᵀ, and J⁻¹ (1, 1, 1)ᵀ = n̂ / h (n̂ the base plane's
normal, h the signed height of p4), so the range bias

    b = (σ_r² / 2) Σ_i ∂²p4/∂r_i² = (σ_r² / 2) (1 - T) n̂ / h,  T = Σ_i r_i² A_i² / (9 V²)

is normal to the base plane: its parallel part vanishes at second order.
The same computation for station errors (J ∂²p4/∂δ_ik² = -|g_ik|² (1,1,1)ᵀ +
(2 g_ik,k - 1) e_i, g_ik = ∂p4/∂δ_ik) gives a bias of the same order,

    b_stations = -(σ_p² / 2) (1 + T) n̂ / h,

so station errors do not leave the estimate unbiased beyond first order (the
Monte Carlo in tests/test_propagation.py confirms both laws).
Near the plane V = A h / 3 (A the base triangle's area) and A_i → A_i⁰, the
areas of the triangles (foot, p_j, p_k), so b·n̂ ≈ -σ_r² Σ_i r_i² (A_i⁰)² /
(2 A² h³): the normal bias grows like 1/h³.

Pure computation on arrays; statuses flag where a formula diverges.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.api import trilaterate
from roundoff.core import portable
from roundoff.core.status import Status

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Propagation:
    """First- and second-order error propagation at points p4 (batch shape ...).

    covariance: (..., 3, 3) per unit variance (multiply by σ²); relative_error:
    σ_p4/σ (...); bias_per_variance: (..., 3) range bias per σ_r²; its parts
    normal (signed along n̂, ...) and parallel (..., 3) to the base plane;
    status: DEGENERATE_STATIONS (collinear stations) or ON_BASE_PLANE (p4 on
    the base plane: values inf).
    """

    covariance: FloatArray
    relative_error: FloatArray
    bias_per_variance: FloatArray
    bias_normal: FloatArray
    bias_parallel: FloatArray
    status: npt.NDArray[np.uint8]
    station_bias_per_variance: FloatArray  # (..., 3): station-error bias per σ_p²


def _geometry(stations: Any, points: Any) -> tuple[FloatArray, FloatArray]:
    st = np.asarray(stations, dtype=np.float64)
    pt = np.asarray(points, dtype=np.float64)
    if st.shape[-2:] != (3, 3):
        raise ValueError(f"stations must have shape (..., 3, 3), got {st.shape}")
    if pt.shape[-1:] != (3,):
        raise ValueError(f"points must have shape (..., 3), got {pt.shape}")
    shape = np.broadcast_shapes(st.shape[:-2], pt.shape[:-1])
    return (
        np.broadcast_to(st, (*shape, 3, 3)).reshape(-1, 3, 3),
        np.broadcast_to(pt, (*shape, 3)).reshape(-1, 3),
    )


def propagate(stations: Any, points: Any) -> Propagation:
    """Closed-form first- and second-order propagation at the true points.

    Parameters
    ----------
    stations : array-like, shape (..., 3, 3)
    points : array-like, shape (..., 3)
        The true points p4.

    Returns
    -------
    Propagation
    """
    st, p4 = _geometry(stations, points)
    shape = np.broadcast_shapes(np.shape(stations)[:-2], np.shape(points)[:-1])
    rows = p4[:, None, :] - st  # (N, 3, 3): p4 - p_i
    r2 = (rows * rows).sum(axis=2)  # r_i²
    a, b, c = rows[:, 0], rows[:, 1], rows[:, 2]
    # Face normals times twice their areas: (p4 - p_j) × (p4 - p_k), i opposite.
    faces = np.stack([np.cross(b, c), np.cross(c, a), np.cross(a, b)], axis=1)  # (N, 3, 3)
    det = portable.dot(a, np.cross(b, c))  # det J = ±6V
    nrm = np.cross(st[:, 1] - st[:, 0], st[:, 2] - st[:, 0])
    nn = portable.norm(nrm)
    status = np.zeros(st.shape[0], dtype=np.uint8)
    degenerate = ~(nn > 0)
    flat = ~degenerate & (det == 0)
    status[degenerate] = int(Status.DEGENERATE_STATIONS)
    status[flat] = int(Status.ON_BASE_PLANE)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = faces / det[:, None, None]  # row i: J⁻¹ e_i (columns of J⁻¹)
        # Σ_i r_i² g_i g_iᵀ, and its trace Σ r_i² |g_i|²
        cov = portable.total((r2[:, :, None, None] * g[:, :, :, None]) * g[:, :, None, :], axis=1)
        T = portable.dot(r2, portable.total(g * g, axis=2))
        n_hat = nrm / nn[:, None]
        h = portable.dot(p4 - st[:, 0], n_hat)
        bias = ((1 - T) / (2 * h))[:, None] * n_hat
        sbias = (-(1 + T) / (2 * h))[:, None] * n_hat
    bad = status != 0
    sbias[bad] = np.inf
    cov[bad] = np.inf
    T = np.where(bad, np.inf, T)
    bias[bad] = np.inf
    with np.errstate(invalid="ignore"):  # inf · 0 on the flagged rows, overwritten next
        normal = portable.dot(bias, np.where(bad[:, None], 0, n_hat))
    normal = np.where(bad, np.inf, normal)
    # inf · 0 on the flagged rows is NaN by design: they are overwritten just below.
    with np.errstate(invalid="ignore"):
        parallel = bias - normal[:, None] * n_hat
    parallel[bad] = np.inf
    return Propagation(
        cov.reshape(*shape, 3, 3),
        np.sqrt(T).reshape(shape),
        bias.reshape(*shape, 3),
        normal.reshape(shape),
        parallel.reshape(*shape, 3),
        status.reshape(shape),
        sbias.reshape(*shape, 3),
    )


def station_covariance(
    stations: Any, ranges_or_points: Any, sigma_p: float, *, points: Any | None = None
) -> FloatArray:
    """First-order covariance of p4 from station-coordinate errors of std ``sigma_p``.

    Parameters
    ----------
    stations : array-like, shape (..., 3, 3)
        p1, p2, p3.
    ranges_or_points : array-like
        Ranges (..., 3); unused when ``points`` is given.
    points : array-like, shape (..., 3), optional
        The true points p4.
    sigma_p : float

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    return propagate(stations, _points(stations, ranges_or_points, points)).covariance * sigma_p**2


def range_covariance(
    stations: Any, ranges_or_points: Any, sigma_r: float, *, points: Any | None = None
) -> FloatArray:
    """First-order covariance of p4 from range errors of std ``sigma_r``.

    Parameters
    ----------
    stations : array-like, shape (..., 3, 3)
        p1, p2, p3.
    ranges_or_points : array-like
        Ranges (..., 3); unused when ``points`` is given.
    points : array-like, shape (..., 3), optional
        The true points p4.
    sigma_r : float

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    return propagate(stations, _points(stations, ranges_or_points, points)).covariance * sigma_r**2


def station_bias(
    stations: Any, ranges_or_points: Any, sigma_p: float, *, points: Any | None = None
) -> FloatArray:
    """Second-order bias of p4 from station-coordinate errors of std ``sigma_p``.

    Parameters
    ----------
    stations : array-like, shape (..., 3, 3)
        p1, p2, p3.
    ranges_or_points : array-like
        Ranges (..., 3); unused when ``points`` is given.
    points : array-like, shape (..., 3), optional
        The true points p4.
    sigma_p : float

    Returns
    -------
    ndarray, shape (..., 3)
    """
    pts = _points(stations, ranges_or_points, points)
    return propagate(stations, pts).station_bias_per_variance * sigma_p**2


def range_bias(
    stations: Any, ranges_or_points: Any, sigma_r: float, *, points: Any | None = None
) -> FloatArray:
    """Second-order bias of p4 from range errors of std ``sigma_r``.

    Parameters
    ----------
    stations : array-like, shape (..., 3, 3)
        p1, p2, p3.
    ranges_or_points : array-like
        Ranges (..., 3); unused when ``points`` is given.
    points : array-like, shape (..., 3), optional
        The true points p4.
    sigma_r : float

    Returns
    -------
    ndarray, shape (..., 3)
    """
    return (
        propagate(stations, _points(stations, ranges_or_points, points)).bias_per_variance
        * sigma_r**2
    )


def _points(stations: Any, ranges: Any, points: Any | None) -> FloatArray:
    """The true p4: given, or the upper solution of the exact ranges."""
    if points is not None:
        return np.asarray(points, dtype=np.float64)
    return trilaterate(stations, ranges, method="compensated").upper.astype(np.float64)


def jacobian(stations: Any, points: Any) -> tuple[FloatArray, FloatArray]:
    """Generic first-order Jacobians by implicit differentiation (the closed form's check).

    Parameters
    ----------
    stations : array-like, shape (N, 3, 3)
    points : array-like, shape (N, 3)

    Returns
    -------
    tuple of ndarray
        ∂p4/∂(stations) (N, 3, 9) and ∂p4/∂(ranges) (N, 3, 3), built column by column.
    """
    st, p4 = _geometry(stations, points)
    rows = p4[:, None, :] - st
    eye = np.broadcast_to(np.eye(3), rows.shape)
    Jinv = np.stack([portable.solve(rows, eye[:, :, k]) for k in range(3)], axis=2)
    r = portable.norm(rows, axis=2)
    d_st = (Jinv[:, :, :, None] * rows[:, None, :, :]).reshape(-1, 3, 9)
    d_r = Jinv * r[:, None, :]
    return d_st, d_r


@dataclass(frozen=True)
class MonteCarlo:
    """Sample mean error (3,) with its standard error (3,), covariance (3, 3), sample size."""

    mean_error: FloatArray
    mean_error_se: FloatArray
    covariance: FloatArray
    samples: int


def monte_carlo(
    stations: Any,
    point: Any,
    *,
    sigma_p: float = 0.0,
    sigma_r: float = 0.0,
    samples: int = 200_000,
    seed: int = 0,
    method: str = "compensated",
) -> MonteCarlo:
    """Perturb one configuration, re-solve in float64, and return the error statistics.

    Perturbations come in antithetic pairs (ε, -ε): the first-order error cancels
    in each pair's mean, so the bias (second order) is measured with a standard
    error of order σ² instead of σ / sqrt(samples). Samples without a real
    solution keep the foot point, as :func:`roundoff.trilaterate` does.

    Parameters
    ----------
    stations : array-like, shape (3, 3)
    point : array-like, shape (3,)
        The true p4; the branch on its side is followed.
    sigma_p, sigma_r : float
        Std of station coordinates and of ranges.
    samples : int
    seed : int
    method : str
        The evaluation that re-solves.

    Returns
    -------
    MonteCarlo
    """
    st = np.asarray(stations, dtype=np.float64)
    p4 = np.asarray(point, dtype=np.float64)
    half = samples // 2
    rng = np.random.default_rng(seed)
    r = portable.norm(st - p4, axis=1)
    e_st = sigma_p * portable.normal(rng, (half, 3, 3))
    e_r = sigma_r * portable.normal(rng, (half, 3))
    n = np.cross(st[1] - st[0], st[2] - st[0])
    side = np.sign(float(portable.dot(p4 - st[0], n))) or 1.0
    errs = []
    for sgn in (1.0, -1.0):
        noisy_st = st + sgn * e_st
        sol = trilaterate(noisy_st, r + sgn * e_r, method=method)
        nn = np.cross(noisy_st[:, 1] - noisy_st[:, 0], noisy_st[:, 2] - noisy_st[:, 0])
        upper_side = np.sign(portable.dot(nn, n)) == side
        errs.append(np.where(upper_side[:, None], sol.upper, sol.lower) - p4)
    pair_mean = (errs[0] + errs[1]) / 2
    all_err = np.concatenate(errs)
    # Sums over the samples run row after row (numpy reduces a leading axis in order);
    # np.cov would go through BLAS.
    mean = pair_mean.sum(axis=0) / half
    dev = pair_mean - mean
    se = np.sqrt((dev * dev).sum(axis=0) / (half - 1)) / np.sqrt(half)
    centred = all_err - all_err.sum(axis=0) / all_err.shape[0]
    cov = (centred[:, :, None] * centred[:, None, :]).sum(axis=0) / (all_err.shape[0] - 1)
    return MonteCarlo(mean, se, cov, 2 * half)


def foot_point_relative_error(stations: Any, points: Any, step: float = 1e-4) -> FloatArray:
    """σ_q/σ_p of the foot point q of formula (12) for station errors, at fixed ranges.

    For points on the base plane (the paper's Fig. 4(b)), where the height is not
    determined to first order; by central differences of q in the 9 station
    coordinates, evaluated in float64.

    Parameters
    ----------
    stations : array-like, shape (..., 3, 3)
    points : array-like, shape (..., 3)
    step : float
        Relative to the stations' size.

    Returns
    -------
    ndarray
        The batch shape.
    """
    st, p4 = _geometry(stations, points)
    r = portable.norm(st - p4[:, None, :], axis=2)
    size = float(np.abs(st[:, [1, 2]] - st[:, [0]]).max())
    h = step * size
    acc = np.zeros(st.shape[0])
    for k in range(9):
        d = np.zeros((3, 3))
        d[k // 3, k % 3] = h
        up = trilaterate(st + d, r, method="compensated")
        dn = trilaterate(st - d, r, method="compensated")
        fu = (up.upper + up.lower) / 2  # the foot point (midpoint of the branches)
        fd = (dn.upper + dn.lower) / 2
        slope = (fu - fd) / (2 * h)
        acc += portable.total(slope * slope, axis=1)
    return np.sqrt(acc)
