"""Error propagation: closed forms against the generic Jacobian and Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest

from roundoff import Status
from roundoff.metrics import propagation

ANG = np.radians([90.0, 210.0, 330.0])
FIG4A = np.stack([1000 * np.cos(ANG), 1000 * np.sin(ANG), np.zeros(3)], axis=1)
CAP = np.array([[-1000.0, 0, 0], [1000, 0, 0], [0, 20, 0]])  # nearly collinear stations


@pytest.mark.parametrize(
    "point", [[500.0, -300.0, 8000.0], [3000.0, 2000.0, 400.0], [-100.0, 50.0, 40.0]]
)
def test_closed_form_covariance_equals_generic_jacobian(point):
    d_st, d_r = propagation.jacobian(FIG4A, point)
    pr = propagation.propagate(FIG4A, point)
    np.testing.assert_allclose(d_r[0] @ d_r[0].T, pr.covariance, rtol=1e-9)
    np.testing.assert_allclose(d_st[0] @ d_st[0].T, pr.covariance, rtol=1e-9)
    np.testing.assert_allclose(np.sqrt(np.trace(pr.covariance)), pr.relative_error, rtol=1e-12)


def _within(mc_value, mc_se, analytic, rel=0.03, n_se=5.0):
    return abs(mc_value - analytic) <= n_se * mc_se + rel * abs(analytic)


@pytest.mark.parametrize(
    ("stations", "point", "sigma"),
    [
        (FIG4A, [500.0, -300.0, 4000.0], 5.0),
        (FIG4A, [500.0, -300.0, 40.0], 0.2),  # near the base plane
        (CAP, [300.0, 400.0, 500.0], 0.5),  # nearly collinear stations
    ],
)
def test_monte_carlo_agrees_with_covariance_and_both_biases(stations, point, sigma):
    pr = propagation.propagate(stations, point)
    n_hat = np.cross(stations[1] - stations[0], stations[2] - stations[0])
    n_hat /= np.linalg.norm(n_hat)
    for kind in ("ranges", "stations"):
        kw = {"sigma_r": sigma} if kind == "ranges" else {"sigma_p": sigma}
        mc = propagation.monte_carlo(stations, point, samples=200_000, seed=3, **kw)
        # Covariance: the relative error within 2% (sampling error ~0.3% here).
        rel_mc = np.sqrt(np.trace(mc.covariance)) / sigma
        assert rel_mc == pytest.approx(float(pr.relative_error), rel=0.02)
        bias = pr.bias_per_variance if kind == "ranges" else pr.station_bias_per_variance
        b_n = float(bias @ n_hat)
        mc_n = float(mc.mean_error @ n_hat) / sigma**2
        se_n = float(np.sqrt(mc.mean_error_se**2 @ n_hat**2)) / sigma**2
        assert _within(mc_n, se_n, b_n), (kind, mc_n, se_n, b_n)
        # the parallel part: zero at second order
        par = mc.mean_error - (mc.mean_error @ n_hat) * n_hat
        assert np.all(np.abs(par) <= 5 * mc.mean_error_se + 1e-3 * abs(b_n) * sigma**2)


def test_station_errors_bias_the_estimate_contrary_to_the_claim():
    pr = propagation.propagate(FIG4A, [500.0, -300.0, 4000.0])
    mc = propagation.monte_carlo(FIG4A, [500.0, -300.0, 4000.0], sigma_p=5.0, samples=200_000)
    # bias many standard errors away from zero, and equal to -(1 + T)/(2h) per σ_p²
    assert abs(mc.mean_error[2]) > 50 * mc.mean_error_se[2]
    T = float(pr.relative_error) ** 2
    assert float(pr.station_bias_per_variance[2]) == pytest.approx(-(1 + T) / 8000)


def test_normal_bias_grows_like_inverse_cube_of_height():
    heights = np.array([40.0, 20.0, 10.0, 5.0])
    pts = np.stack([np.full(4, 300.0), np.full(4, -200.0), heights], axis=1)
    pr = propagation.propagate(FIG4A, pts)
    b = -pr.bias_normal
    assert np.all(np.diff(np.log(b)) / np.diff(np.log(heights)) == pytest.approx(-3.0, abs=0.01))
    # the asymptotic law: b·n ≈ -Σ r_i² (A_i⁰)² / (2 A² h³), A_i⁰ the in-plane areas
    foot = np.array([300.0, -200.0, 0.0])
    A = 0.5 * np.linalg.norm(np.cross(FIG4A[1] - FIG4A[0], FIG4A[2] - FIG4A[0]))
    law = 0.0
    for i in range(3):
        j, k = [m for m in range(3) if m != i]
        Ai = 0.5 * np.linalg.norm(np.cross(FIG4A[j] - foot, FIG4A[k] - foot))
        law += np.sum((foot - FIG4A[i]) ** 2) * Ai**2
    law /= 2 * A**2 * heights**3
    dev = np.abs(b / law - 1)
    assert dev[0] < 1e-2  # 0.55% at h = 40
    assert np.all(np.diff(dev) < 0)  # and the law's error vanishes as h → 0


def test_parallel_bias_is_zero_over_the_acquisition_area():
    x, y = np.meshgrid(np.linspace(-4000, 4000, 9), np.linspace(-4000, 4000, 9))
    pts = np.stack([x.ravel(), y.ravel(), np.full(x.size, 8000.0)], axis=1)
    pr = propagation.propagate(FIG4A, pts)
    assert np.max(np.abs(pr.bias_parallel)) < 1e-12 * np.max(np.abs(pr.bias_normal))


def test_singular_inputs_get_statuses_not_nan():
    on_plane = propagation.propagate(FIG4A, [100.0, 200.0, 0.0])
    assert int(on_plane.status) == Status.ON_BASE_PLANE and np.isinf(on_plane.relative_error)
    collinear = propagation.propagate([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [0.5, 0.5, 1.0])
    assert int(collinear.status) == Status.DEGENERATE_STATIONS
    # No propagation through degenerate stations: an infinite error, flagged, never NaN.
    assert np.isinf(collinear.relative_error)
    with pytest.raises(ValueError, match="stations"):
        propagation.propagate(np.zeros((3, 2)), [0, 0, 1])


def test_public_helpers_scale_with_sigma():
    r = np.linalg.norm(FIG4A - [500.0, -300.0, 8000.0], axis=1)
    c1 = propagation.range_covariance(FIG4A, r, 1.0)
    c2 = propagation.station_covariance(FIG4A, r, 2.0)
    np.testing.assert_allclose(c2, 4 * c1, rtol=1e-6)
    b = propagation.range_bias(FIG4A, r, 3.0)
    assert b.shape == (3,) and b[2] < 0
    assert propagation.station_bias(FIG4A, r, 1.0)[2] < b[2] / 9


def test_errors_command_writes_figures_with_monte_carlo_checks(tmp_path, capsys):
    from roundoff.cli import main

    assert main(["errors", "--out", str(tmp_path), "--grid", "9", "--samples", "20000"]) == 0
    text = (tmp_path / "README.md").read_text()
    for title in (
        "Fig. 4(a)",
        "Fig. 4(b)",
        "Fig. 5: normal range bias / σ_r² at height 4000",
        "Fig. 5: normal range bias / σ_r² at height 40",
    ):
        assert title in text
    pngs = list((tmp_path / "figures").glob("*.png"))
    assert len(pngs) == 4 and all(p.read_bytes().startswith(b"\x89PNG") for p in pngs)
    out = capsys.readouterr().out
    for key in ("fig4a_max", "fig5_4000_max", "fig5_40_max"):
        line = next(ln for ln in out.splitlines() if ln.startswith(key))
        analytic = float(line.split("analytic ")[1].split(",")[0])
        mc = float(line.split("Monte Carlo ")[1])
        assert mc == pytest.approx(analytic, rel=0.05)
