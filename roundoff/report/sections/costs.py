"""Cost: counted operations (deterministic, used by the recommendation) and, for
information, nanoseconds measured on this machine. The one machine-dependent section."""

from __future__ import annotations

import numpy as np

from roundoff.analysis.table import fmt
from roundoff.report.blocks import Section, Table
from roundoff.report.context import Context


def build(ctx: Context) -> list[Section]:
    """The cost section: operations counted, nanoseconds measured.

    Parameters
    ----------
    ctx : Context
        The measured table, families and advice.

    Returns
    -------
    list of Section
    """
    methods = list(ctx.ops) or sorted(set(ctx.cols["method"].tolist()))
    timings = ctx.timings or {}
    rows = []
    for m in methods:
        o = ctx.ops.get(m, {})
        t = timings.get(m, {})
        rows.append(
            [
                m,
                fmt(o.get("float32", np.nan)),
                fmt(o.get("float64", np.nan)),
                fmt(t.get("float32", np.nan)),
                fmt(t.get("float64", np.nan)),
            ]
        )
    n = ctx.meta.get("timing batch", "")
    return [
        Section(
            "Cost (operations counted; timings of this machine)",
            [
                "Operations per solve are counted (`roundoff.metrics.cost`: elementwise "
                "floating-point operations of the evaluation on a fixed batch) and decide the "
                "recommendation; "
                "they are the same on every machine. The nanoseconds per solve were measured "
                f"on this machine ({n}; best of 3) and are information only: they vary from run "
                "to run, which is why no decision uses them.",
                Table(
                    [
                        "method",
                        "operations / solve float32",
                        "operations / solve float64",
                        "ns / solve float32 (this machine)",
                        "ns / solve float64 (this machine)",
                    ],
                    rows,
                ),
            ],
        )
    ]
