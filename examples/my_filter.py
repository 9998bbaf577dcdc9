"""A user's own tracking filter, for ``roundoff track --filter examples.my_filter:ekf``: a
textbook extended Kalman filter on the ranges (every anchor at once, the conventional
covariance update (I − KH)P), in the dtype of its inputs. The harness judges it
statistically beside its own filters (roundoff.tracking.user)."""

from __future__ import annotations

from typing import Any

import numpy as np


def ekf(
    stations: Any, ranges: Any, x0: Any, p0: Any, *, dt: float, q: float, sigma: float
) -> tuple[Any, Any]:
    """Estimates at steps 0 … T: states (N, T + 1, 6), covariances (N, T + 1, 6, 6)."""
    dtype = ranges.dtype
    N, T, n = ranges.shape
    eye = np.eye(3)
    F = np.block([[eye, dt * eye], [0 * eye, eye]]).astype(dtype)
    cube, square = dt * dt * dt, dt * dt
    Q = (q * np.block([[cube / 3 * eye, square / 2 * eye], [square / 2 * eye, dt * eye]])).astype(
        dtype
    )
    R = (sigma * sigma * np.eye(n)).astype(dtype)
    x, P = x0.copy(), p0.copy()
    states = np.empty((N, T + 1, 6), dtype=dtype)
    covs = np.empty((N, T + 1, 6, 6), dtype=dtype)
    states[:, 0], covs[:, 0] = x, P
    for k in range(T):
        x = x @ F.T
        P = F @ P @ F.T + Q
        d = x[:, None, :3] - stations
        predicted = np.sqrt((d * d).sum(axis=2))
        H = np.zeros((N, n, 6), dtype=dtype)
        H[..., :3] = d / predicted[..., None]
        Ht = H.transpose(0, 2, 1)
        K = np.linalg.solve(H @ P @ Ht + R, H @ P).transpose(0, 2, 1)  # P Hᵀ S⁻¹ (S, P symmetric)
        x = x + (K @ (ranges[:, k] - predicted)[..., None])[..., 0]
        P = (np.eye(6, dtype=dtype) - K @ H) @ P
        states[:, k + 1], covs[:, k + 1] = x, P
    return states, covs
