"""Correct rounding: how often the frame evaluations give the exact answer itself, and
how often ``certified`` needs its exact evaluation (docs/certified.md)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.analysis.table import Cols, distinct
from roundoff.report.blocks import Section, Table
from roundoff.report.context import Context

#: The evaluations compared; those missing from the results are left out.
COMPARED = ("stable", "compensated", "certified")
#: Cases per sweep value on which certified's fast path is run for its share.
SHARE_INSTANCES = 50


def exact_answer_share(cols: Cols, rows: npt.NDArray[Any]) -> float:
    """Percent of ``rows`` answered exactly (the results' ``exact_answer`` column,
    docs/metrics.md#exact-answers).

    Parameters
    ----------
    cols : dict of str to ndarray
        The results table's columns.
    rows : ndarray of bool or intp
        The rows counted (a mask or indices).

    Returns
    -------
    float
        NaN where no row is selected.
    """
    picked = np.asarray(cols["exact_answer"][rows], dtype=bool)
    return 100.0 * float(picked.mean()) if picked.size else float("nan")


def _stage_cells(ctx: Context, family: str, dtype: str) -> list[str]:
    """certified's fast-path and exact-evaluation shares (percent) on the family's cases."""
    fam = ctx.families.get(family)
    if fam is None:
        return ["–", "–"]
    from roundoff.methods.certified import stage_shares

    batch = fam.generate(dtype, instances=SHARE_INSTANCES)
    with np.errstate(all="ignore"):
        st, rg = batch.stations.astype(dtype), batch.ranges.astype(dtype)
    left, exact = stage_shares(st, rg)
    return [f"{100.0 * (1.0 - left):.1f}", f"{100.0 * exact:.1f}"]


def build(ctx: Context) -> list[Section]:
    """The correct-rounding section: per family and precision, the share of exact answers
    of stable, compensated and certified, and the shares of certified's stages.

    Parameters
    ----------
    ctx : Context
        The measured table and families.

    Returns
    -------
    list of Section
    """
    cols = ctx.cols
    present = set(distinct(cols["method"])[0].tolist())
    methods = [m for m in COMPARED if m in present]
    if "certified" not in methods:
        return []
    rows = []
    measured = {(f, p) for f, p, _ in ctx.index}
    for family in ctx.family_names:
        for precision in ("float32", "float64", "mixed"):
            if (family, precision) not in measured:
                continue
            cells = [family, precision]
            for m in methods:
                share = exact_answer_share(cols, ctx.rows(family, precision, m))
                cells.append("–" if np.isnan(share) else f"{share:.1f}")
            cells += _stage_cells(ctx, family, precision) if precision != "mixed" else ["–", "–"]
            rows.append(cells)
    header = ["family", "precision"] + [f"{m} exact %" for m in methods]
    header += [
        f"certified fast path % ({SHARE_INSTANCES} per value)",
        "certified exact evaluation %",
    ]
    return [
        Section(
            "Correct rounding",
            [
                "The share of cases answered *exactly*: the exact status and, where there "
                "is an answer, all six coordinates equal to the exact solution rounded once "
                "([docs/metrics.md](docs:metrics.md#exact-answers)). `certified` proves "
                "that for every case it answers from its fast path and computes the rest "
                "exactly "
                "([docs/certified.md](docs:certified.md#what-the-bound-decides)); the last "
                "columns are the share its fast path decides and the share it evaluates "
                "exactly (float32 cases go through the float64 fast path first, "
                "[docs/certified.md](docs:certified.md#the-float64-stage)). In the mixed "
                "precision its "
                "float64 answer is rounded again to float32 "
                "([docs/certified.md](docs:certified.md#mixed)).",
                Table(
                    header,
                    rows,
                ),
            ],
        )
    ]
