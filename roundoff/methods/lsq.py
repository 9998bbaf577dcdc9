"""``lsq``: ``scipy.optimize.least_squares`` on the sphere residuals (baseline).

What many Python users write: minimise Σ (|p - p_i| - r_i)² from the
stations' centroid, with scipy's default method and tolerances. Registered
only when scipy is installed (the ``report`` extra). It computes in float64
whatever the data dtype, one case at a time, so the harness runs it on a
subsample. Starting from the centroid — which lies in the base plane, where
the gradient has no normal component — it tends to stay in the plane: a
least-squares point that is no intersection is flagged NOT_CONVERGED.
"""

from __future__ import annotations

import numpy as np

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.core.status import Status, new_status
from roundoff.methods.registry import register

try:
    from scipy.optimize import least_squares
except ImportError:  # pragma: no cover - exercised where scipy is absent
    least_squares = None


def _solve_one(st: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, bool]:
    def residual(p: np.ndarray) -> np.ndarray:
        return np.linalg.norm(st - p, axis=1) - r

    res = least_squares(residual, st.mean(axis=0))
    return res.x, bool(res.success)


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
        nn = float(nrm @ nrm)
        if not nn > 0:
            status[k] = int(Status.DEGENERATE_STATIONS)
            upper[k] = lower[k] = np.nan
            continue
        try:
            p, ok = _solve_one(st, r)
        except ValueError:
            # scipy refuses a start where the residuals are not finite (lengths whose
            # squares overflow): that row's status, not the batch's failure.
            status[k] = int(Status.OVERFLOW)
            upper[k] = lower[k] = np.nan
            continue
        # The mirror image across the base plane is the other branch.
        h = float((p - st[0]) @ nrm) / nn
        mirror = p - 2 * h * nrm
        upper[k], lower[k] = (p, mirror) if h >= 0 else (mirror, p)
        scale = max(float(np.abs(r).max()), float(np.abs(v1).max()), float(np.abs(v2).max()))
        residual = float(np.abs(np.linalg.norm(st - p, axis=1) - r).max())
        if not ok or residual > 1e-6 * scale:
            status[k] = int(Status.NOT_CONVERGED)
    dt = stations.dtype
    return MethodOutput(upper.astype(dt), lower.astype(dt), status)


if least_squares is not None:
    register(
        "lsq",
        "scipy.optimize.least_squares from the centroid (float64 inside) — baseline",
        faithful=False,
        degree=2,
        expensive=True,
        lapack=True,
    )(evaluate)
