"""The worst cases found by fuzzing, replayed with the current code."""

from __future__ import annotations

from roundoff.analysis.table import fmt
from roundoff.core.dtypes import PRECISION_BITS
from roundoff.report.blocks import Section, Table
from roundoff.report.context import Context


def build(ctx: Context) -> list[Section]:
    """The fuzzing section: each method's worst case found, replayed on today's code.

    Parameters
    ----------
    ctx : Context
        The measured table, families and advice.

    Returns
    -------
    list of Section
    """
    if not ctx.found:
        return []
    rows = []
    for f in ctx.found:
        cap = PRECISION_BITS.get(str(f["precision"]), 53.0)
        recorded = min(float(f["bits_lost"]), cap)
        rows.append(
            [
                str(f["method"]),
                str(f["precision"]),
                fmt(recorded),
                fmt(float(f.get("replayed", float("nan")))),
                "`" + str(f["stations"]) + "`",
                "`" + str(f["ranges"]) + "`",
                str(f["file"]),
            ]
        )
    return [
        Section(
            "Worst cases found by fuzzing",
            [
                "`roundoff fuzz` results in `found/`: the worst case per method and "
                "precision, exact hex floats; bits lost when found (capped at the precision) "
                "and now, replayed with the current code (an evaluation changed since is "
                "measured as it is).",
                Table(
                    [
                        "method",
                        "precision",
                        "bits lost when found",
                        "bits lost now",
                        "stations",
                        "ranges",
                        "file",
                    ],
                    rows,
                ),
            ],
        )
    ]
