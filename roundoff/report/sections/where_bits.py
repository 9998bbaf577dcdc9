"""Where the bits go: the localization's verdict per family × evaluation."""

from __future__ import annotations

import numpy as np

from roundoff.analysis.table import fmt
from roundoff.localize import culprits as where
from roundoff.report import figures
from roundoff.report.blocks import Block, Section, Table
from roundoff.report.context import Context


def table(found: list[where.Culprit], precision: str) -> Table:
    """Per family × evaluation: the dominant intermediate and what fixing it recovers.

    Parameters
    ----------
    found : list of Culprit
    precision : str

    Returns
    -------
    Table
    """
    rows = [
        [
            c.family,
            c.method,
            f"{c.cases} / {c.total}",
            f"{c.median_bits:.1f}",
            fmt(c.median_rho),
            f"**{c.culprit_text()}**" if c.explained else c.culprit_text(),
            f"{c.recovered:.1f}",
            "—" if not np.isfinite(c.cm_recovered) else f"{c.cm_recovered:.1f}",
            c.diagnosis,
        ]
        for c in found
        if c.precision == precision
    ]
    return Table(
        [
            "family",
            "method",
            f"answered cases losing ≥ {where.LOSS_BITS:g} bits",
            "median bits lost",
            "median ρ (compute units)",
            "dominant (share of cases)",
            "median bits recovered fixing it",
            "bits recovered, D3 D4 B1 B2 all exact",
            "verdict",
        ],
        rows,
    )


def build(ctx: Context) -> list[Section]:
    """The where-the-bits-go section: culprits per family and evaluation, and the figure.

    Parameters
    ----------
    ctx : Context
        The measured table, families and advice.

    Returns
    -------
    list of Section
    """
    found = ctx.culprits
    if not found:
        return []
    blocks: list[Block] = [
        "Every answer is p± = foot ± height · normal, and formula (12) builds foot and height "
        "from D3, D4, B1, B2 "
        "([docs/math.md](docs:math.md#notation-and-the-cayley-menger-quantities)). "
        "For every answered case the harness re-assembled the "
        "answer with one intermediate replaced by its exact value rounded to the compute dtype "
        "and measured the final error again (`roundoff.localize.trace.localize`). A case's "
        "culprit is "
        "the intermediate whose fixing recovers the most bits (within "
        f"{where.TIE_BITS} bit a Cayley–Menger quantity is named before foot or height: the "
        "cause before the symptom). Cases without an answer have no error to localize and are "
        "left out.",
        f"Per family and evaluation, over the answered cases that lose at least "
        f"{where.LOSS_BITS:g} bits: the culprits and the share of cases each is the culprit "
        "of; the median bits recovered by fixing each case's culprit alone; and the bits "
        "recovered by making D3, D4, B1, B2 exact all at once. **Bold**: fixing one "
        f"intermediate recovers at least {where.EXPLAINS:.0%} of the median bits lost. "
        "Otherwise the verdict is: the four quantities together (correlated errors); none, "
        f"when the loss is spread over foot, height and normal and the median ρ ≤ "
        f"{where.RHO_FAULT:g} (in compute-dtype units: the problem's conditioning, not the "
        "evaluation's fault); formula (12) itself (with the quantities correctly rounded it "
        "still loses: its basis v1, v2 is nearly parallel); or spread. Groups with fewer than "
        "20 losing cases (or 1%) are left out.",
    ]
    if ctx.wants(figures.where_figure_name("float64")):
        fams = ctx.with_role("where_figure")
        # Only the rows and columns it draws go to the drawing process.
        c = ctx.cols
        rows = np.isin(c["family"], fams) & np.isin(c["method"], figures.WHERE_METHODS)
        rows &= c["precision"] == "float64"
        keys = ["family", "method", "precision", "value", "parameter", "bits_lost"]
        keys += [f"bits_{name}" for name in figures.WHERE_DRAWN]
        f = ctx.draw(figures.where_figure, {k: c[k][rows] for k in keys}, fams, "float64")
        if f:
            blocks.append(f)
    for precision in ("float64", "float32", "mixed"):
        if any(c.precision == precision for c in found):
            blocks += [f"**{precision}**", table(found, precision)]
    return [Section("Where the bits go", blocks)]
