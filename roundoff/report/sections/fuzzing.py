"""The worst cases found by fuzzing, replayed with the current code."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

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
                judged_text(f) if "rho" in f else "—",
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
                "measured as it is), with the replayed worst case's ρ, κ and band as "
                "`roundoff fuzz` prints them: a case with ρ ≤ 10 loses its bits to the "
                "problem's conditioning, not to the method. A new search may find other "
                "cases; each file keeps the one its search found.",
                Table(
                    [
                        "method",
                        "precision",
                        "bits lost when found",
                        "bits lost now",
                        "its ρ, κ, band now",
                        "stations",
                        "ranges",
                        "file",
                    ],
                    rows,
                ),
            ],
        )
    ]


def judged_text(row: Mapping[str, Any]) -> str:
    """One case's ρ, κ and band, as ``roundoff fuzz`` and the fuzzing table write them.

    Parameters
    ----------
    row : dict
        Scalars ``rho``, ``kappa``, ``in_band`` (one case of
        :func:`roundoff.harness.fuzz.judged`).

    Returns
    -------
    str
        E.g. "ρ 3.1, κ 2.3e+07, in the band": ρ ≤ 10 is the problem's conditioning.
    """
    band = ", in the band" if bool(row["in_band"]) else ""
    return f"ρ {float(row['rho']):.3g}, κ {float(row['kappa']):.3g}{band}"
