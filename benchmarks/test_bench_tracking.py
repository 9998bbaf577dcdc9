"""Filter steps per second of the tracking filters (6 states, 4 range anchors, one core).

A step is one track's time update and its four range updates. ``compiled`` is the EKF
in the UD form through :mod:`roundoff.kernels.kalman`; ``numpy`` the same filters
vectorised over the tracks; ``python loop`` FilterPy's ExtendedKalmanFilter, one
track and one step at a time, the way a user writes a filter first. Each result's
``extra_info`` holds steps/s and the ratio to the Python loop measured in the same run.
"""

from __future__ import annotations

import numpy as np
import pytest

from roundoff.cases.tracks import load_track_families
from roundoff.tracking import track

from .conftest import best_rate

TRACKS, STEPS = 2000, 50


@pytest.fixture(scope="module")
def tracks():
    return load_track_families()["t_precise"].generate("float64", 0, count=TRACKS, steps=STEPS)


@pytest.fixture(scope="module")
def python_loop(tracks):
    pytest.importorskip("filterpy")
    from roundoff.tracking.peers import run_peer

    few = 20
    inputs = track(
        tracks.stations[:few], tracks.ranges[:few], tracks.x0[:few], tracks.p0,
        dt=tracks.dt, q=tracks.q, sigma=tracks.sigma, form="conventional",
    ).inputs  # fmt: skip
    return best_rate(lambda: run_peer("filterpy_ekf", inputs), few * STEPS, rounds=2)


@pytest.mark.parametrize(
    "form, engine", [("ud", "compiled"), ("sqrt", "compiled"), ("ud", "numpy"), ("sqrt", "numpy")]
)
def test_bench_tracking(benchmark, tracks, python_loop, form, engine):
    b = tracks
    kw = dict(dt=b.dt, q=b.q, sigma=b.sigma, coupling="ekf", form=form, engine=engine)
    track(b.stations[:2], b.ranges[:2, :2], b.x0[:2], b.p0, **kw)  # compile or load
    res = benchmark.pedantic(
        track, args=(b.stations, b.ranges, b.x0, b.p0), kwargs=kw, rounds=3, iterations=1
    )
    rate = TRACKS * STEPS / benchmark.stats.stats.min
    benchmark.extra_info.update(
        {"steps_per_second": rate, "python_loop_steps_per_second": python_loop,
         "ratio_to_python_loop": rate / python_loop}
    )  # fmt: skip
    print(f"\n{form} {engine}: {rate:.3g} steps/s, {rate / python_loop:.0f}x the Python loop")
    assert np.isfinite(res.states).all()
