"""``lsq`` and ``lsq_linear``: ``scipy.optimize.least_squares`` on the sphere residuals
(baselines).

What a Python user writes: minimise Σ (|p - p_i| - r_i)² with scipy's default
tolerances and the analytic Jacobian; the other branch is the answer's mirror image in
the stations' plane. ``lsq`` starts off that plane (the centroid lifted along the
plane's normal by the mean range, on the upper side): from the centroid itself (in the
plane, where the gradient has no normal component) the iteration cannot leave the
plane. ``lsq_linear`` starts where most code does, at the linearized solution: the two
differences of the sphere equations, 2(p_i - p_1)·x = |p_i|² - |p_1|² - r_i² + r_1²
(i = 2, 3), solved for their minimum-norm x (what ``numpy.linalg.lstsq`` returns,
written here as Aᵀ(AAᵀ)⁻¹b without LAPACK). That point lies on the line through both
intersection points, at the foot of the origin's perpendicular: off the stations' plane
on the origin's side, and in the plane (so no intersection is found) when the origin is
in it. ``method="lm"`` (MINPACK) rather than the default ``"trf"``, run by
:func:`roundoff.methods.minpack.lm` (the same iterates without least_squares's wrapping):
trf solves its subproblems by LAPACK's SVD, whose last bits follow the machine's BLAS
kernel, and MINPACK calls no BLAS, so the baseline's rows are the same on every
machine of one scipy build. Registered only when scipy is installed (the ``report``
extra). It computes in float64 whatever the data dtype, one case at a time, so the
harness runs it on a subsample. A least-squares point that is no intersection is
flagged NOT_CONVERGED.
"""

from __future__ import annotations

from importlib.util import find_spec
from typing import Any

import numpy as np

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.core.status import Status, new_status
from roundoff.methods import minpack
from roundoff.methods.registry import register

#: scipy is imported on the first solve, not with roundoff: scipy.optimize alone took
#: 0.7 s of the 1.0 s ``import roundoff`` (every process, every subprocess of the tests).
HAVE_SCIPY = find_spec("scipy") is not None


def _lengths(d: np.ndarray) -> np.ndarray:
    return np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])


def _solve_one(st: np.ndarray, r: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, bool]:
    # MINPACK asks for the Jacobian at the point whose residuals it has just had: the
    # differences and distances of that point are kept, not computed again (the same
    # operations on the same numbers, so the same bits).
    last: list[Any] = [None, None, None]

    def geometry(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = p.tobytes()
        if last[0] != key:
            d = p - st
            last[:] = key, d, _lengths(d)
        return last[1], last[2]

    def residual(p: np.ndarray) -> np.ndarray:
        return geometry(p)[1] - r

    def jacobian(p: np.ndarray) -> np.ndarray:
        d, dist = geometry(p)
        return d / dist[:, None]

    with np.errstate(all="ignore"):
        return minpack.lm(residual, jacobian, start)


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """a·b of 3-vectors, left to right (numpy's 1-D ``@`` goes through BLAS's ddot)."""
    return float(a[0] * b[0] + a[1] * b[1] + a[2] * b[2])


def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches by a nonlinear least-squares solve (scipy), always in float64.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    MethodOutput
        upper, lower (N, 3) cast back to the compute dtype
        (docs/math.md#formula-12-and-the-branch-order) and the
        (N,) flags the evaluation decides itself.
    """
    return _solved(stations, ranges, _lifted_centroid)


def evaluate_linear(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """:func:`evaluate` started from the linearized (minimum-norm) solution.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)

    Returns
    -------
    MethodOutput
        As :func:`evaluate`'s.
    """
    return _solved(stations, ranges, _linearized)


def _lifted_centroid(st: np.ndarray, r: np.ndarray, nrm: np.ndarray, nn: float) -> np.ndarray:
    lift = float(np.abs(r).sum()) / 3 / np.sqrt(nn)
    return np.asarray((st[0] + st[1] + st[2]) / 3 + lift * nrm)


def _linearized(st: np.ndarray, r: np.ndarray, nrm: np.ndarray, nn: float) -> np.ndarray:
    # Rows 2(p_i - p_1), right side |p_i|² - |p_1|² - r_i² + r_1²; x = Aᵀ(AAᵀ)⁻¹b.
    a = [2 * (st[i] - st[0]) for i in (1, 2)]
    b = [_dot(st[i], st[i]) - _dot(st[0], st[0]) - r[i] * r[i] + r[0] * r[0] for i in (1, 2)]
    g11, g12, g22 = _dot(a[0], a[0]), _dot(a[0], a[1]), _dot(a[1], a[1])
    det = g11 * g22 - g12 * g12
    y1, y2 = (g22 * b[0] - g12 * b[1]) / det, (g11 * b[1] - g12 * b[0]) / det
    return np.asarray(y1 * a[0] + y2 * a[1])


def _solved(stations: FloatArray, ranges: FloatArray, start_of: Any) -> MethodOutput:
    n = stations.shape[0]
    st64 = stations.astype(np.float64)
    rg64 = ranges.astype(np.float64)
    upper = np.empty((n, 3))
    lower = np.empty((n, 3))
    status = new_status((n,))
    for k in range(n):
        st, r = st64[k], rg64[k]
        v1, v2 = st[1] - st[0], st[2] - st[0]
        nrm = np.cross(v1, v2)
        nn = _dot(nrm, nrm)
        if not nn > 0:
            status[k] = int(Status.DEGENERATE_STATIONS)
            upper[k] = lower[k] = np.nan
            continue
        with np.errstate(all="ignore"):
            start = start_of(st, r, nrm, nn)
        if not np.isfinite(start).all():
            status[k] = int(Status.OVERFLOW)
            upper[k] = lower[k] = np.nan
            continue
        try:
            p, ok = _solve_one(st, r, start)
        except ValueError:
            # scipy refuses a start where the residuals are not finite (lengths whose
            # squares overflow): that row's status, not the batch's failure.
            status[k] = int(Status.OVERFLOW)
            upper[k] = lower[k] = np.nan
            continue
        # The mirror image across the base plane is the other branch.
        h = _dot(p - st[0], nrm) / nn
        mirror = p - 2 * h * nrm
        upper[k], lower[k] = (p, mirror) if h >= 0 else (mirror, p)
        scale = max(float(np.abs(r).max()), float(np.abs(v1).max()), float(np.abs(v2).max()))
        residual = float(np.abs(_lengths(p - st) - r).max())
        if not ok or residual > 1e-6 * scale:
            status[k] = int(Status.NOT_CONVERGED)
    dt = stations.dtype
    return MethodOutput(upper.astype(dt), lower.astype(dt), status)


if HAVE_SCIPY:
    register(
        "lsq",
        "scipy.optimize.least_squares (MINPACK LM) from off the plane, float64 — baseline",
        faithful=False,
        degree=2,
        expensive=True,
    )(evaluate)
    register(
        "lsq_linear",
        "scipy.optimize.least_squares (MINPACK LM) from the linearized solution — baseline",
        faithful=False,
        degree=2,
        expensive=True,
    )(evaluate_linear)
