"""The tracking conclusions, each by a stated rule: whether the fix's bias must be
anticipated, and which formulation to use per precision.

Bias (Thomas & Ros 2005, Section VI: the bias "must not be ignored" and should be
anticipated in a tracking filter): on a family, the loosely coupled filter with the
bias subtracted is compared with the one without, track by track: d = the mean squared
position error over the last quarter of the steps, debiased minus plain. Subtracting
the bias **matters** where the mean of d is below zero by more than
:data:`Z_BIAS` standard errors, **harms** where it is above zero by more, and the data
**cannot tell** otherwise. A track that failed in either filter is left out and counted.

Formulation, per precision: round-off is the gate, statistics the rank. A formulation
(coupling and form) is **eligible** if on no family any of its tracks failed or lost
positive definiteness. The eligible ones rank by their statistical efficiency, the
median over the families of the position RMSE at the track's end over the posterior
Cramér–Rao bound (lower first); those within a factor :data:`RMSE_TIE` of the best tie
and rank by their worst state error against the exact recursion (e_u, lower first),
then by steps per second.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from roundoff.core import portable
from roundoff.tracking.filters import track
from roundoff.tracking.model import FAILED

#: Standard errors the mean paired difference must clear to decide (about 95%).
Z_BIAS = 2.0
#: Median RMSE/PCRB within this factor of the best eligible one ranks as equal.
RMSE_TIE = 1.1


def paired_verdict(d: Any) -> tuple[str, float, float]:
    """The bias rule on paired differences d (debiased minus plain).

    Parameters
    ----------
    d : array-like, shape (N,)

    Returns
    -------
    (verdict, mean, standard error) : tuple
        verdict "matters", "harms" or "cannot tell".
    """
    x = np.asarray(d, dtype=np.float64)
    n = x.size
    if n < 2:
        return "cannot tell", float("nan"), float("nan")
    mean = float(portable.total(x, axis=0)) / n
    dev = x - mean
    se = math.sqrt(float(portable.total(dev * dev, axis=0)) / (n - 1) / n)
    if mean + Z_BIAS * se < 0:
        return "matters", mean, se
    if mean - Z_BIAS * se > 0:
        return "harms", mean, se
    return "cannot tell", mean, se


def bias_verdict(batch: Any, form: str = "ud", dtype: str = "float64") -> dict[str, Any]:
    """The bias rule on one family's tracks.

    Parameters
    ----------
    batch : roundoff.cases.tracks.TrackBatch
    form : str
        The covariance form both filters use.
    dtype : str
        Data and arithmetic.

    Returns
    -------
    dict
        rmse_plain, rmse_debiased (m, over the last quarter), mean and se of d (m²),
        verdict, tracks judged, tracks left out.
    """
    b = batch
    kw = dict(dt=b.dt, q=b.q, sigma=b.sigma, form=form, dtype=dtype)
    runs = [
        track(b.stations, b.ranges, b.x0, b.p0, coupling=c, **kw)
        for c in ("loose", "loose_debiased")
    ]
    T1 = b.states.shape[1]
    late = slice(T1 - max(T1 // 4, 1), T1)
    mse = []
    for r in runs:
        e = r.states[:, late, :3] - b.states[:, late, :3]
        mse.append(portable.total(portable.total(e * e, axis=-1), axis=-1) / e.shape[1])
    ok = np.ones(b.states.shape[0], dtype=bool)
    for r in runs:
        ok &= ~((r.flags & FAILED) > 0).any(axis=1) & np.isfinite(mse[0]) & np.isfinite(mse[1])
    verdict, mean, se = paired_verdict(mse[1][ok] - mse[0][ok])
    return {
        "rmse_plain": math.sqrt(float(np.mean(mse[0][ok]))) if ok.any() else float("nan"),
        "rmse_debiased": math.sqrt(float(np.mean(mse[1][ok]))) if ok.any() else float("nan"),
        "mean_difference": mean,
        "standard_error": se,
        "verdict": verdict,
        "tracks": int(ok.sum()),
        "left_out": int((~ok).sum()),
    }


def rank_formulations(rows: list[dict[str, Any]], precision: str) -> list[dict[str, Any]]:
    """Our formulations at one precision, eligible ones first in the rule's order.

    Parameters
    ----------
    rows : list of dict
        The tracking sweep's rows (:func:`roundoff.harness.tracking.run_tracking`).
    precision : str

    Returns
    -------
    list of dict
        coupling, form, eligible, worst_eu, nees_in_band (mean), rmse_over_pcrb and
        steps_per_second (medians), families.
    """
    mine = [r for r in rows if r["precision"] == precision and r["form"] not in ("filterpy", "own")]
    keys = sorted({(r["coupling"], r["form"]) for r in mine})
    out = []
    for coupling, form in keys:
        rs = [r for r in mine if (r["coupling"], r["form"]) == (coupling, form)]
        eligible = all(r["failed_tracks"] == 0 and r["not_pd_steps"] == 0 for r in rs)
        worst = max(r["state_eu_max"] for r in rs)
        out.append(
            {
                "coupling": coupling,
                "form": form,
                "eligible": eligible,
                "worst_eu": worst,
                "nees_in_band": float(np.mean([r["nees_in_band"] for r in rs])),
                "rmse_over_pcrb": float(np.median([r["rmse_over_pcrb"] for r in rs])),
                "steps_per_second": float(np.median([r["steps_per_second"] for r in rs])),
                "families": len(rs),
            }
        )
    return sorted(out, key=_order_key(out))


def advice_sentence(ranked: list[dict[str, Any]], precision: str) -> str:
    """The recommendation :func:`rank_formulations`' order gives, in one sentence (with
    the best tightly and loosely coupled formulations and the numbers that ranked them).

    Parameters
    ----------
    ranked : list of dict
        From :func:`rank_formulations`.
    precision : str

    Returns
    -------
    str
        Markdown (formulations in backticks).
    """
    if not ranked:
        return f"**{precision}**: nothing was measured"
    top = ranked[0]
    tight = next((e for e in ranked if e["coupling"] in ("ekf", "ukf")), None)
    loose = next((e for e in ranked if e["coupling"].startswith("loose")), None)
    say = (
        f"**{precision}**: use `{top['coupling']}` in the `{top['form']}` form"
        if top["eligible"]
        else f"**{precision}**: no formulation kept every track; least bad "
        f"`{top['coupling']}`/`{top['form']}`"
    )
    if tight and loose:
        say += (
            f" (best tightly coupled: `{tight['coupling']}`/`{tight['form']}`, median "
            f"RMSE/PCRB {tight['rmse_over_pcrb']:.3g}, worst e_u {tight['worst_eu']:.3g}; "
            f"best loosely coupled: `{loose['coupling']}`/`{loose['form']}`, "
            f"{loose['rmse_over_pcrb']:.3g} and {loose['worst_eu']:.3g})."
        )
    return say


def _order_key(entries: list[dict[str, Any]]) -> Any:
    """Eligible first; among them those within RMSE_TIE of the best median RMSE/PCRB
    tie and go by worst e_u, then speed; the rest by RMSE/PCRB."""
    eligible = [e["rmse_over_pcrb"] for e in entries if e["eligible"]]
    best = min(eligible) if eligible else math.inf

    def key(e: dict[str, Any]) -> tuple[Any, ...]:
        tied = e["eligible"] and e["rmse_over_pcrb"] <= RMSE_TIE * best
        ratio = e["rmse_over_pcrb"] if math.isfinite(e["rmse_over_pcrb"]) else math.inf
        return (not e["eligible"], 0.0 if tied else ratio, e["worst_eu"],
                -e["steps_per_second"])  # fmt: skip

    return key
