"""The error-propagation report: the paper's Figures 4 and 5, each with its Monte Carlo
check (pure: returns sections for :mod:`roundoff.report`'s renderers)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core import portable
from roundoff.metrics import propagation
from roundoff.report import Figure, Section, Table, _plt, _png, fmt

ANG = np.array([90.0, 210.0, 330.0]) * (np.pi / 180.0)
#: Fig. 4(a): equilateral stations on a circle of radius 1000 in the XY plane.
FIG4A = np.stack([1000 * portable.cos(ANG), 1000 * portable.sin(ANG), np.zeros(3)], axis=1)
#: Fig. 4(b): stations almost aligned along the X axis (the offset 50 is our choice).
FIG4B = np.array([[-1000.0, 0.0, 0.0], [1000.0, 0.0, 0.0], [0.0, 50.0, 0.0]])
HALF = 4000.0


def _grid(n: int, z: float) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    axis = np.linspace(-HALF, HALF, n)
    x, y = np.meshgrid(axis, axis)
    return axis, np.stack([x.ravel(), y.ravel(), np.full(x.size, z)], axis=1)


def _heatmap(
    values: npt.NDArray[Any], n: int, title: str, label: str, name: str, log: bool = True
) -> Figure:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.2, 4.2))
    data = values.reshape(n, n)
    shown = np.log10(np.abs(data)) if log else data
    im = ax.imshow(shown, origin="lower", extent=(-HALF, HALF, -HALF, HALF), cmap="viridis")
    fig.colorbar(im, ax=ax, label=("log10 " if log else "") + label)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    return Figure(name, title, _png(fig))


def _check_points(values: npt.NDArray[Any], pts: npt.NDArray[Any]) -> list[int]:
    """The grid points checked by Monte Carlo: the maximum, the minimum, the centre, two corners."""
    finite = np.where(np.isfinite(values), np.abs(values), -np.inf)
    idx = [
        int(np.argmax(finite)),
        int(np.argmin(np.where(np.isfinite(values), np.abs(values), np.inf))),
    ]
    centre = int(np.argmin(portable.norm(pts[:, :2], axis=1)))
    idx += [centre, 0, len(pts) - 1]
    return list(dict.fromkeys(idx))


def build(
    n: int = 81, samples: int = 200_000, seed: int = 0
) -> tuple[list[Section], dict[str, Any]]:
    """The error-propagation report: closed forms against Monte Carlo.

    It is long because it lays out the report's three sections in reading order
    (Fig. 4(a), Fig. 4(b), Fig. 5 with their tables and headline numbers).

    Parameters
    ----------
    n : int
        Grid points per side.
    samples : int
        Monte Carlo samples per checked point.
    seed : int

    Returns
    -------
    sections : list of Section
    headline : dict
        The headline numbers (analytic, Monte Carlo), for the CLI to print.
    """
    sections = [
        Section(
            "Error propagation (Thomas & Ros 2005, Section IV)",
            [
                "Closed forms of `roundoff.metrics.propagation` (first-order covariance; "
                "second-order biases) "
                "against Monte Carlo (antithetic pairs, re-solved in float64 with `compensated`). "
                f"Fig. 4(a) and Fig. 5 on grids of {n} × {n} points, Fig. 4(b) on "
                f"{max(n // 3, 9)} × {max(n // 3, 9)}, over x, y ∈ [-4000, 4000]; Monte Carlo "
                f"with {samples} samples at the grid's maximum, minimum, centre and two corners "
                "— the distinct ones among them (where two coincide, fewer rows are shown)."
            ],
        )
    ]
    headline: dict[str, Any] = {}

    # Fig. 4(a): σ_p4/σ_p at z = 8000.
    _, pts = _grid(n, 8000.0)
    pr = propagation.propagate(FIG4A, pts)
    rel = pr.relative_error
    sigma = 1.0
    rows = []
    for i in _check_points(rel, pts):
        mc = propagation.monte_carlo(FIG4A, pts[i], sigma_p=sigma, samples=samples, seed=seed)
        rows.append(
            [
                f"({pts[i, 0]:.0f}, {pts[i, 1]:.0f})",
                fmt(float(rel[i])),
                fmt(float(np.sqrt(np.trace(mc.covariance))) / sigma),
            ]
        )
    headline["fig4a_max"] = (float(np.nanmax(rel)), float(rows[0][2]))
    sections.append(
        Section(
            "Fig. 4(a): σ_p4/σ_p, stations on a circle of radius 1000, z = 8000",
            [
                _heatmap(
                    rel, n, "Fig. 4(a): σ_p4/σ_p at z = 8000", "σ_p4/σ_p", "fig4a.png", log=False
                ),
                f"Maximum over the area: analytic {fmt(float(np.nanmax(rel)))}, "
                f"Monte Carlo {rows[0][2]}.",
                Table(["point (x, y)", "analytic σ_p4/σ_p", f"Monte Carlo (σ_p = {sigma})"], rows),
            ],
        )
    )

    # Fig. 4(b): on the base plane; the 3D height is undetermined to first order.
    n_b = max(n // 3, 9)
    _, pts_b = _grid(n_b, 0.0)
    status = propagation.propagate(FIG4B, pts_b).status
    rel_b = propagation.foot_point_relative_error(FIG4B, pts_b)
    rows = []
    for i in _check_points(rel_b, pts_b):
        foot_mc = _foot_point_mc(FIG4B, pts_b[i], sigma, samples, seed)
        rows.append([f"({pts_b[i, 0]:.0f}, {pts_b[i, 1]:.0f})", fmt(float(rel_b[i])), fmt(foot_mc)])
    sections.append(
        Section(
            "Fig. 4(b): stations almost aligned, points on the base plane",
            [
                "On the base plane every point has status ON_BASE_PLANE "
                f"({int(np.sum(status != 0))} of {status.size}): the first-order height error is "
                "infinite. Shown instead is the foot point's error σ_q/σ_p (formula (12) without "
                "its height term), by central differences.",
                _heatmap(
                    rel_b,
                    n_b,
                    "Fig. 4(b): foot point σ_q/σ_p on the base plane",
                    "σ_q/σ_p",
                    "fig4b.png",
                ),
                Table(
                    ["point (x, y)", "σ_q/σ_p (differences)", f"Monte Carlo (σ_p = {sigma})"], rows
                ),
            ],
        )
    )

    # Fig. 5: normal range bias / σ_r² at heights 4000 and 40.
    for z, sig in ((4000.0, 5.0), (40.0, 0.2)):
        _, pts5 = _grid(n, z)
        pr5 = propagation.propagate(FIG4A, pts5)
        bn = pr5.bias_normal
        rows = []
        for i in _check_points(bn, pts5):
            # Second order holds while σ_p4 ≪ h: shrink σ_r where the geometry amplifies it.
            s_i = min(sig, z / (50 * float(pr5.relative_error[i])))
            mc = propagation.monte_carlo(FIG4A, pts5[i], sigma_r=s_i, samples=samples, seed=seed)
            rows.append(
                [
                    f"({pts5[i, 0]:.0f}, {pts5[i, 1]:.0f})",
                    fmt(float(bn[i])),
                    fmt(float(mc.mean_error[2]) / s_i**2),
                    fmt(float(mc.mean_error_se[2]) / s_i**2),
                    fmt(s_i),
                    fmt(float(np.abs(mc.mean_error[:2]).max()) / s_i**2),
                ]
            )
        headline[f"fig5_{int(z)}_max"] = (float(np.nanmax(np.abs(bn))), abs(float(rows[0][2])))
        worst = fmt(float(np.nanmax(np.abs(bn))))
        par = fmt(float(np.nanmax(np.abs(pr5.bias_parallel))))
        figure = _heatmap(
            bn,
            n,
            f"Fig. 5: b·n̂ / σ_r² at z = {z:.0f} (log10 |·|; all negative: toward the plane)",
            "|b·n̂| / σ_r²",
            f"fig5_{int(z)}.png",
        )
        text = (
            f"Maximum |b·n̂|/σ_r² over the area: analytic {worst}, Monte Carlo {rows[0][2]} "
            f"(σ_r = {rows[0][4]}). The parallel part is zero at second order (largest "
            f"analytic value over the area: {par})."
        )
        head = [
            "point (x, y)",
            "analytic b·n̂/σ_r²",
            "Monte Carlo",
            "± (1 s.e.)",
            "σ_r used",
            "MC |parallel|/σ_r²",
        ]
        sections.append(
            Section(
                f"Fig. 5: normal range bias / σ_r² at height {z:.0f}",
                [figure, text, Table(head, rows)],
            )
        )
    return sections, headline


def _foot_point_mc(stations: Any, point: Any, sigma: float, samples: int, seed: int) -> float:
    """Monte Carlo σ_q/σ_p of the foot point (midpoint of the two branches)."""
    from roundoff.api import trilaterate

    st = np.asarray(stations, dtype=np.float64)
    p = np.asarray(point, dtype=np.float64)
    rng = np.random.default_rng(seed)
    r = portable.norm(st - p, axis=1)
    noisy = st + sigma * portable.normal(rng, (samples, 3, 3))
    sol = trilaterate(noisy, np.broadcast_to(r, (samples, 3)), method="compensated")
    q = (sol.upper + sol.lower) / 2 - p
    dev = q - q.sum(axis=0) / samples
    # trace of the sample covariance, summed row after row (np.cov goes through BLAS)
    return float(np.sqrt((dev * dev).sum() / (samples - 1))) / sigma
