"""The recommendation: most accurate, cost-aware choice and Pareto front per regime."""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.analysis import recommend
from roundoff.analysis.table import with_count
from roundoff.report import figures
from roundoff.report.blocks import Block, Section, Table
from roundoff.report.context import Context, pct

RULE = (
    "Derived by `roundoff.analysis.recommend` from the table, by this rule: every case is scored "
    "in bits lost (a total loss counts P bits; a case whose exact problem has no real "
    "solution counts 0 bits when its status is right or within the band, P when it is "
    "wrong); per regime, the **most accurate** methods are those within "
    f"{recommend.NOISE_BITS:g} bit of the best p99 (several names: a tie); **use** is the "
    f"cheapest method within {recommend.WITHIN_BITS:g} bit of the best p99, cost being "
    "counted floating-point operations per solve (deterministic; timings never decide); "
    "the **Pareto front** lists the methods no other beats on both p99 bits and cost. "
    "'overall' takes each method's worst regime. Every tie and the order that lists it: "
    "[docs/verdicts.md](docs:verdicts.md#three-stations-the-recommendation)."
)


def _names(a: Any, names: list[str]) -> str:
    """Methods by name; one whose p99 comes from fewer than P99_MIN_CASES cases (a slow
    peer's subsample) with its count."""
    shown = [with_count(n, a.score(n).cases) for n in names]
    return "any of " + ", ".join(shown) if len(shown) > 1 else (shown[0] if shown else "—")


def _front(a: Any) -> str:
    """The Pareto front with the numbers that decide it: each method's p99 bits lost (two
    decimals, so that the 0.5- and 1-bit rules can be checked) and its operations."""
    parts = []
    for name in a.pareto:
        sc = a.score(name)
        parts.append(f"{name} {sc.p99_bits:.2f} · {sc.ops:.0f}")
    return "; ".join(parts) or "—"


def build(ctx: Context) -> list[Section]:
    """The recommendation: which evaluation to use per precision and regime, and why.

    Parameters
    ----------
    ctx : Context
        The measured table, families and advice.

    Returns
    -------
    list of Section
    """
    advice = ctx.advice
    rows = []
    for a in advice:
        if a.nobody_answers:
            what = "no case has a solution" if a.no_solution else "every case lost"
            rows.append(
                [a.precision, a.regime, f"no method answers ({what})"]
                + ["—"] * 6
                + [str(a.scores[0].cases if a.scores else 0)]
            )
            continue
        use = a.score(a.use[0])
        rows.append(
            [
                a.precision,
                a.regime,
                _names(a, a.most_accurate),
                f"{a.best_bits:.2f} (limit {a.best_bits + recommend.WITHIN_BITS:.2f})",
                f"**{' or '.join(a.use)}**",
                f"{use.p99_bits:.2f}",
                f"{use.ops:.0f}" if np.isfinite(use.ops) else "not counted",
                _front(a),
                pct(use.no_answer),
                str(use.cases),
            ]
        )
    table = Table(
        [
            "precision",
            "regime",
            "most accurate",
            f"best p99 bits lost (+ {recommend.WITHIN_BITS:g} bit: the limit for 'use')",
            "use (cost-aware)",
            "its p99 bits lost",
            "its operations / solve",
            "Pareto front, cheapest first (p99 bits lost · operations)",
            "its no-answer share",
            "cases",
        ],
        rows,
    )
    blocks: list[Block] = [RULE, table]
    mixed = recommend.mixed_advice(advice)
    if mixed:
        blocks.append("**" + mixed.split(":", 1)[0] + ":**" + mixed.split(":", 1)[1])
    blocks.append("Evidence, line by line:")
    blocks.append("\n".join(f"- {a.precision}, {a.regime}: {a.sentence()}" for a in advice))
    if ctx.wants(figures.COST_ACCURACY):
        pts = []
        for a in advice:
            if a.regime != "overall (worst regime)":
                continue
            front = set(a.pareto)
            pts += [(a.precision, s.method, s.ops, s.p99_bits, s.method in front) for s in a.scores]
        fig = ctx.draw(figures.cost_accuracy_figure, pts)
        if fig:
            blocks.append(fig)
    return [Section("Recommendation", blocks)]
