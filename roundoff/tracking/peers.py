"""FilterPy's and pykalman's filters on the same tracks (the optional ``peers`` extra).

Each track runs through one FilterPy object, a Python loop over its steps, on the
inputs a roundoff filter recorded (:class:`roundoff.tracking.model.TrackInputs`), so
the exact recursion of that roundoff filter is the exact recursion of the peer's
formulation too:

- ``filterpy_kf``: ``KalmanFilter`` on the loose inputs (the fix z and its R each epoch;
  an epoch without a fix only predicts) — its update is Joseph's form;
- ``filterpy_srkf``: ``SquareRootKalmanFilter`` on the same (QR-based, R's Cholesky factor);
- ``filterpy_ekf``: ``ExtendedKalmanFilter`` on the ranges (the batch EKF);
- ``filterpy_ukf``: ``UnscentedKalmanFilter`` with ``MerweScaledSigmaPoints(6, 1, 2, 0)``
  (our weights); its time update is the unscented transform of the posterior's sigma
  points through the motion (plus Q) where ours is F x and F P Fᵀ + Q, and its update
  draws the sigma points again from that prediction, as ours does. Its result carries
  the inputs with ``ukf_predict`` "unscented" and FilterPy's own float64 weights, and the
  exact recursion replays that formulation (:func:`roundoff.truth.tracking.recursion`);
- ``pykalman_kf``: pykalman's ``KalmanFilter.filter_update`` on the loose inputs
  (predict, then P − K H P with its gain through a pseudo-inverse of S).

FilterPy and pykalman compute in float64 (its own identity matrices and temporaries are float64
whatever the inputs): its rows are float32 data computed in float64 where the inputs
were float32. A ``LinAlgError`` (the Cholesky factorization of the sigma points, an
inverse) or a non-finite state stops that track: FAILED from that step on.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from roundoff.tracking.model import FAILED, NO_FIX, TrackInputs, TrackResult

#: The peers, by the coupling whose inputs they take.
PEERS = {
    "filterpy_kf": "loose",
    "filterpy_srkf": "loose",
    "filterpy_ekf": "ekf",
    "filterpy_ukf": "ukf",
    "pykalman_kf": "loose",
}


def _filterpy() -> Any:
    try:
        import filterpy.kalman as kalman  # type: ignore[import-untyped]
    except ImportError as exc:  # pragma: no cover - the extra is installed for tests
        raise ImportError(
            "the tracking peers need FilterPy: pip install 'roundoff[peers]'"
        ) from exc
    return kalman


class _PyKalman:
    """pykalman's streaming update behind FilterPy's predict/update interface."""

    def __init__(self, inputs: TrackInputs, t: int) -> None:
        try:
            from pykalman import KalmanFilter  # type: ignore[import-untyped]
        except ImportError as exc:  # pragma: no cover - the extra is installed for tests
            raise ImportError("pykalman_kf needs pykalman: pip install 'roundoff[peers]'") from exc
        self.kf = KalmanFilter(
            transition_matrices=inputs.F.astype(np.float64),
            observation_matrices=np.hstack([np.eye(3), np.zeros((3, 3))]),
            transition_covariance=inputs.Q.astype(np.float64),
        )
        self.x = inputs.x0[t].astype(np.float64)
        self.P = inputs.P0[t].astype(np.float64)

    def predict(self) -> None:
        """Nothing: pykalman predicts and corrects in one call (update or skip)."""

    def update(self, z: Any, R: Any) -> None:
        self.x, self.P = self.kf.filter_update(
            self.x, self.P, observation=z.ravel(), observation_covariance=R
        )

    def skip(self) -> None:
        self.x, self.P = self.kf.filter_update(self.x, self.P, observation=None)


def _make(name: str, inputs: TrackInputs, t: int, kalman: Any) -> Any:
    F = inputs.F.astype(np.float64)
    Q = inputs.Q.astype(np.float64)
    x0 = inputs.x0[t].astype(np.float64)
    P0 = inputs.P0[t].astype(np.float64)
    if name == "pykalman_kf":
        return _PyKalman(inputs, t)
    if name == "filterpy_srkf":
        f = kalman.SquareRootKalmanFilter(6, 3)
        f.x, f.F, f.Q, f.P = x0.reshape(6, 1).copy(), F, Q, P0
        f.H = np.hstack([np.eye(3), np.zeros((3, 3))])
        return f
    if name == "filterpy_ukf":
        assert inputs.stations is not None and inputs.r is not None
        a = inputs.stations[t].astype(np.float64)
        points = kalman.MerweScaledSigmaPoints(6, alpha=1.0, beta=2.0, kappa=0.0)

        def hx(x: Any) -> Any:
            return np.sqrt(((x[:3] - a) ** 2).sum(axis=1))

        def fx(x: Any, dt: float) -> Any:
            return F @ x

        f = kalman.UnscentedKalmanFilter(6, a.shape[0], 1.0, hx, fx, points)
        f.x, f.P, f.Q = x0.copy(), P0.copy(), Q
        f.R = float(inputs.r) * np.eye(a.shape[0])
        return f
    cls = kalman.ExtendedKalmanFilter if name == "filterpy_ekf" else kalman.KalmanFilter
    n_z = inputs.stations.shape[1] if inputs.stations is not None else 3
    f = cls(6, n_z)
    f.x, f.F, f.Q, f.P = x0.reshape(6, 1).copy(), F, Q, P0.copy()
    if name == "filterpy_kf":
        f.H = np.hstack([np.eye(3), np.zeros((3, 3))])
    else:
        assert inputs.r is not None
        f.R = float(inputs.r) * np.eye(n_z)
    return f


def _step(name: str, f: Any, inputs: TrackInputs, t: int, k: int) -> bool:
    """One predict and update; whether the epoch's measurement was used."""
    f.predict()
    if name in ("filterpy_kf", "filterpy_srkf", "pykalman_kf"):
        assert inputs.used is not None and inputs.z is not None and inputs.R is not None
        if not inputs.used[t, k]:
            if name == "pykalman_kf":
                f.skip()
            return False
        z = inputs.z[t, k].astype(np.float64).reshape(3, 1)
        R = inputs.R[t, k].astype(np.float64)
        if name == "filterpy_srkf":
            f.update(z, R2=np.linalg.cholesky(R))
        else:
            f.update(z, R=R)
        return True
    assert inputs.ranges is not None and inputs.stations is not None
    z = inputs.ranges[t, k].astype(np.float64)
    if name == "filterpy_ukf":
        f.update(z)
        return True
    a = inputs.stations[t].astype(np.float64)

    def jacobian(x: Any) -> Any:
        d = x[:3, 0] - a
        H = np.zeros((a.shape[0], 6))
        H[:, :3] = d / np.sqrt((d * d).sum(axis=1))[:, None]
        return H

    def hx(x: Any) -> Any:
        return np.sqrt(((x[:3, 0] - a) ** 2).sum(axis=1)).reshape(-1, 1)

    f.update(z.reshape(-1, 1), jacobian, hx)
    return True


def _covariance(name: str, f: Any) -> Any:
    return f.P if name != "filterpy_srkf" else f.P1_2 @ f.P1_2.T


def run_peer(name: str, inputs: TrackInputs) -> TrackResult:
    """Run one FilterPy filter over every track of a roundoff filter's inputs.

    Parameters
    ----------
    name : str
        One of :data:`PEERS`.
    inputs : TrackInputs
        What a roundoff filter of the coupling ``PEERS[name]`` ran on.

    Returns
    -------
    TrackResult
        float64 estimates; FAILED from the first step that raised a LinAlgError or left
        a non-finite state or covariance.
    """
    if name not in PEERS:
        raise ValueError(f"peer must be one of {sorted(PEERS)}, got {name!r}")
    if inputs.coupling != PEERS[name] and not (
        PEERS[name] == "loose" and inputs.coupling == "loose_debiased"
    ):
        raise ValueError(f"{name} takes the inputs of a {PEERS[name]!r} filter")
    kalman = _filterpy()
    N = inputs.x0.shape[0]
    T = (inputs.z if inputs.z is not None else inputs.ranges).shape[1]  # type: ignore[union-attr]
    states = np.full((N, T + 1, 6), np.nan)
    covs = np.full((N, T + 1, 6, 6), np.nan)
    flags = np.zeros((N, T + 1), dtype=np.uint8)
    for t in range(N):
        f = _make(name, inputs, t, kalman)
        states[t, 0] = np.asarray(f.x, dtype=np.float64).ravel()
        covs[t, 0] = _covariance(name, f)
        for k in range(T):
            try:
                with np.errstate(all="ignore"):
                    used = _step(name, f, inputs, t, k)
                x = np.asarray(f.x, dtype=np.float64).ravel()
                P = np.asarray(_covariance(name, f), dtype=np.float64)
                if not (np.isfinite(x).all() and np.isfinite(P).all()):
                    raise np.linalg.LinAlgError("non-finite state or covariance")
            except (np.linalg.LinAlgError, ValueError):
                flags[t, k + 1 :] |= FAILED
                break
            states[t, k + 1], covs[t, k + 1] = x, P
            flags[t, k + 1] |= 0 if used else NO_FIX
    if name == "filterpy_ukf":
        inputs = _filterpy_ukf_inputs(inputs, kalman)
    return TrackResult(
        name,
        "filterpy",
        "float64",
        "float64",
        states,
        covs,
        flags,
        np.full((N, T + 1), np.nan),
        inputs,
    )


def _filterpy_ukf_inputs(inputs: TrackInputs, kalman: Any) -> TrackInputs:
    """The inputs of FilterPy's UKF recursion: its points' float64 weights, n + λ as it
    scales P before factoring, and its unscented time update."""
    pts = kalman.MerweScaledSigmaPoints(6, alpha=1.0, beta=2.0, kappa=0.0)
    scale = pts.n + (pts.alpha * pts.alpha * (pts.n + pts.kappa) - pts.n)
    weights = (np.asarray(pts.Wm, dtype=np.float64), np.asarray(pts.Wc, dtype=np.float64))
    return replace(inputs, ukf_predict="unscented", ukf_weights=(*weights, np.float64(scale)))
