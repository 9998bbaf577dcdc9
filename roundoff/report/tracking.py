"""The tracking report: the sweep's table, FilterPy's and pykalman's failures, the bias
verdict per family, the recommendation per precision, and four figures (pure: returns
sections for :mod:`roundoff.report`'s renderers)."""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.cases.tracks import TrackFamily
from roundoff.core import portable
from roundoff.report.blocks import Figure, Section, Table
from roundoff.report.plotting import plt_module, png
from roundoff.tracking import FORMS, judge, track
from roundoff.tracking.verdicts import (
    RMSE_TIE,
    Z_BIAS,
    advice_sentence,
    bias_verdict,
    rank_formulations,
)
from roundoff.truth.tracking import TRUTH_BITS, replay

_COLUMNS = [
    ("family", "family"), ("value", "value"), ("precision", "precision"),
    ("arithmetic", "arithmetic"), ("coupling", "coupling"), ("form", "form"),
    ("state_eu_end", "e_u x (end)"), ("cov_eu_end", "e_u P (end)"),
    ("state_eu_max", "e_u x (max)"), ("not_pd_steps", "not-PD steps"),
    ("failed_tracks", "failed tracks"), ("nees_in_band", "NEES in band"),
    ("rmse_over_pcrb", "RMSE/PCRB (end)"), ("truth_missing", "truth missing"),
]  # fmt: skip


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return "—" if np.isnan(v) else f"{v:.3g}"  # NaN: not judged (a user's filter)
    return str(v)


def _table(rows: list[dict[str, Any]]) -> Table:
    return Table([t for _, t in _COLUMNS], [[_cell(r[k]) for k, _ in _COLUMNS] for r in rows])


def _recommendations(rows: list[dict[str, Any]]) -> list[Any]:
    blocks: list[Any] = [
        "Rule: round-off is the gate, statistics the rank. A formulation is eligible at a "
        "precision if none of its tracks failed or lost positive definiteness on any "
        "family; eligible ones rank by the median over the families of the position "
        f"RMSE over the PCRB at the track's end, those within {RMSE_TIE:g}x of the best "
        "tying and ranking by their worst state e_u against the exact recursion, then by "
        "speed (roundoff.tracking.verdicts)."
    ]
    for precision in dict.fromkeys(r["precision"] for r in rows):
        ranked = rank_formulations(rows, precision)
        if not ranked:
            continue
        blocks.append(advice_sentence(ranked, precision))
        header = ["coupling", "form", "eligible", "median RMSE/PCRB", "worst e_u x"]
        header += ["NEES in band", "steps/s"]
        cells = []
        for e in ranked:
            cells.append([e["coupling"], e["form"], "yes" if e["eligible"] else "no"])
            cells[-1] += [_cell(e["rmse_over_pcrb"]), _cell(e["worst_eu"])]
            cells[-1] += [f"{e['nees_in_band']:.2f}", f"{e['steps_per_second']:.3g}"]
        blocks.append(Table(header, cells))
    return blocks


def _bias_section(families: dict[str, TrackFamily], tracks: int, steps: int) -> Section:
    rows = []
    for name, fam in families.items():
        v = bias_verdict(fam.generate("float64", 0, count=tracks, steps=steps))
        rows.append(
            [name, _cell(v["rmse_plain"]), _cell(v["rmse_debiased"]),
             f"{v['mean_difference']:.3g} ± {v['standard_error']:.2g}", v["verdict"],
             f"{v['tracks']} ({v['left_out']} left out)"]
        )  # fmt: skip
    text = (
        "Thomas & Ros (2005) ask that a tracking filter anticipate the fix's range bias. "
        "Rule: loose vs loose_debiased (UD form, float64), track by track, d = mean "
        "squared position error over the last quarter of the steps, debiased minus plain; "
        f"subtracting the bias matters where mean(d) + {Z_BIAS:g}·se < 0, harms where "
        f"mean(d) − {Z_BIAS:g}·se > 0, and the data cannot tell otherwise."
    )
    header = [
        "family",
        "RMSE plain (m)",
        "RMSE debiased (m)",
        "mean d ± se (m²)",
        "verdict",
        "tracks",
    ]
    return Section("Anticipating the bias", [text, Table(header, rows)])


def _min_eigen_figure(fam: TrackFamily, tracks: int, steps: int) -> Figure:
    """λ_min of P over the steps, per form, float32 EKF, on one family's first track."""
    b = fam.generate("float32", 0, count=tracks, steps=steps)
    plt = plt_module()
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for form in FORMS:
        res = track(b.stations, b.ranges, b.x0, b.p0, dt=b.dt, q=b.q, sigma=b.sigma,
                    form=form, dtype="float32")  # fmt: skip
        P = res.covariances[0]
        ok = np.isfinite(P).all(axis=(1, 2))
        lam = np.full(P.shape[0], np.nan)
        if ok.any():
            lam[ok] = portable.symmetric_eigen(P[ok])[0].min(axis=-1)
        ax.plot(np.arange(lam.size), lam, label=form, lw=1)
    ax.set_yscale("symlog", linthresh=1e-12)
    ax.set_xlabel("step")
    ax.set_ylabel("smallest eigenvalue of P")
    ax.legend(fontsize=7)
    caption = (
        f"{fam.name}, float32, EKF, the first track: the smallest eigenvalue of the "
        "covariance each form holds (read in float64), step by step; a line ends where "
        "the filter stopped."
    )
    return Figure("tracking_min_eigenvalue.png", caption, png(fig))


def _rmse_figure(fam: TrackFamily, tracks: int, steps: int) -> Figure:
    """Position RMSE over the steps against the PCRB, float64, three formulations."""
    b = fam.generate("float64", 0, count=tracks, steps=steps)
    plt = plt_module()
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    bound = None
    for coupling, form in (("ekf", "ud"), ("ukf", "sqrt"), ("loose", "ud")):
        res = track(b.stations, b.ranges, b.x0, b.p0, dt=b.dt, q=b.q, sigma=b.sigma,
                    coupling=coupling, form=form)  # fmt: skip
        st = b.stations if coupling != "loose" else b.stations[:, :3]
        s = judge.statistical(res, b.states, st, b.sigma, b.true_model())
        ax.plot(s.rmse, label=f"{coupling}/{form}", lw=1)
        bound = s.pcrb if coupling == "ekf" else bound
    if bound is not None:
        ax.plot(bound, "k--", lw=1, label="PCRB (all anchors)")
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("position RMSE (m)")
    ax.legend(fontsize=7)
    caption = (
        f"{fam.name}, float64, {tracks} tracks: position RMSE against the posterior "
        "Cramér–Rao bound of the ranges of all anchors (loose uses the first three)."
    )
    return Figure("tracking_rmse.png", caption, png(fig))


def _error_figure(fam: TrackFamily, steps: int) -> Figure:
    """e_u of the state over the steps, float32 EKF, every form, the first track, against
    the one exact recursion their shared inputs have."""
    b = fam.generate("float64", 0, count=1, steps=steps)
    plt = plt_module()
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    truth = None
    for form in FORMS:
        res = track(b.stations, b.ranges, b.x0, b.p0, dt=b.dt, q=b.q, sigma=b.sigma,
                    form=form, dtype="float32")  # fmt: skip
        # Every form records the same inputs (F, Q, the start, the ranges): one replay.
        truth = truth or replay(res.inputs, tracks=[0], prec=TRUTH_BITS)
        eu = judge.numerical(res, truth, [0]).state_eu[0]
        lost = np.flatnonzero(np.isinf(eu))
        label = form + (f" (stopped at step {lost[0]})" if lost.size else "")
        ax.plot(np.arange(eu.size), np.where(np.isfinite(eu), eu, np.nan), label=label, lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("e_u of the state (units of u)")
    ax.legend(fontsize=7)
    caption = (
        f"{fam.name}, float32, EKF, the first track: each form's state error against the "
        f"exact recursion ({TRUTH_BITS} bits) in units of float32's u, step by step; a line "
        "ends where the filter stopped."
    )
    return Figure("tracking_error.png", caption, png(fig))


def _nees_figure(families: dict[str, TrackFamily], tracks: int, steps: int) -> Figure:
    """The average NEES over the steps, float64 EKF in the UD form, one line a family,
    with the 95% band of that many tracks."""
    plt = plt_module()
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    band = None
    for name, fam in families.items():
        b = fam.generate("float64", 0, count=tracks, steps=min(steps, fam.steps))
        res = track(b.stations, b.ranges, b.x0, b.p0, dt=b.dt, q=b.q, sigma=b.sigma,
                    form="ud", engine="compiled")  # fmt: skip
        stat = judge.statistical(res, b.states, b.stations, b.sigma, b.true_model())
        ax.plot(np.arange(stat.anees.size), stat.anees, label=name, lw=1)
        band = band or stat.band
    if band is not None:
        lo, hi = (float(np.nanmin(v)) for v in band)
        ax.axhspan(lo, hi, color="0.85", zorder=0, label="95% band")
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("average NEES (6 states)")
    ax.legend(fontsize=7, ncol=2)
    caption = (
        f"Every family's first value, float64, EKF in the UD form, {tracks} tracks: the "
        "average NEES step by step against the two-sided 95% χ² band of that many tracks "
        "(shaded); above it the filter is overconfident, below it too cautious."
    )
    return Figure("tracking_nees.png", caption, png(fig))


def build(
    rows: list[dict[str, Any]], families: dict[str, TrackFamily], command: str
) -> list[Section]:
    """The tracking report's sections.

    Parameters
    ----------
    rows : list of dict
        The tracking sweep's rows.
    families : dict of str to TrackFamily
        The families swept (the bias verdict and the figures rerun some of them).
    command : str
        The command that made the rows.

    Returns
    -------
    list of Section
    """
    ours = [r for r in rows if r["form"] not in ("filterpy", "own")]
    peers = [r for r in rows if r["form"] == "filterpy"]
    users = [r for r in rows if r["form"] == "own"]
    title = Section(
        "Tracking: Kalman filters over range tracks",
        [
            f"Made by `{command}`. Every filter is judged against the exact recursion of "
            "its own rounded inputs (200 bits, checked against 400) and statistically "
            "against the true motion; what each column means: docs/tracking.md."
        ],
        level=1,
    )
    sections = [title, Section("Recommendation", _recommendations(ours))]
    sections.append(_bias_section(families, 50, 200))
    figs: list[Any] = []
    if "t_acquire" in families:
        figs.append(_min_eigen_figure(families["t_acquire"], 4, 60))
    if "t_acquire" in families:
        figs.append(_error_figure(families["t_acquire"], 60))
    if "t_precise" in families:
        figs.append(_rmse_figure(families["t_precise"], 50, 300))
    if families:
        figs.append(_nees_figure(families, 20, 200))
    if figs:
        sections.append(Section("Figures", figs))
    sections.append(Section("Every block", [_table(ours)]))
    if peers:
        text = (
            "FilterPy and pykalman on the inputs our filters ran on (they compute in "
            "float64); FilterPy's UKF predicts by the unscented transform of the "
            "propagated sigma points, and is judged against the exact recursion of that "
            "formulation (docs/tracking.md#peers)."
        )
        sections.append(Section("Peers", [text, _table(peers)]))
    if users:
        sections.append(_user_section(users, ours))
    return sections


def _user_section(users: list[dict[str, Any]], ours: list[dict[str, Any]]) -> Section:
    """A user's filters beside ours on the same blocks: statistically only (no exact
    recursion is known for them), with the best of ours at each precision for scale."""
    blocks: list[Any] = [
        "Your filters (`roundoff track --filter`), run on the same rounded inputs as ours "
        "and judged against the true motion only: their recursion is not known here, so "
        "they have no e_u (—); a track that produced a non-finite estimate is failed from "
        "that step on (roundoff.tracking.user)."
    ]
    for precision in dict.fromkeys(r["precision"] for r in users):
        ranked = rank_formulations(ours, precision)
        best = next((e for e in ranked if e["eligible"]), None)
        for name in dict.fromkeys(r["coupling"] for r in users if r["precision"] == precision):
            mine = [r for r in users if r["precision"] == precision and r["coupling"] == name]
            ratio = float(np.median([r["rmse_over_pcrb"] for r in mine]))
            lost = sum(r["failed_tracks"] for r in mine)
            not_pd = sum(r["not_pd_steps"] for r in mine)
            text = (
                f"{precision}: `{name}` — median RMSE/PCRB {ratio:.3g} over {len(mine)} "
                f"blocks, {lost} tracks failed, {not_pd} steps not positive definite"
            )
            if best is not None:
                text += (
                    f"; the recommended {best['coupling']}/{best['form']} "
                    f"{best['rmse_over_pcrb']:.3g} (median over the families)"
                )
            blocks.append(text + ".")
    blocks.append(_table(users))
    return Section("Your filters", blocks)
