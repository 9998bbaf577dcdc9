"""The summary table: every family × precision × evaluation, accuracy and statuses."""

from __future__ import annotations

from typing import Any

import numpy as np
import pyarrow as pa

from roundoff.analysis.table import Cols, columns, fmt, groups, no_answer_share, quantile
from roundoff.core.status import Status
from roundoff.report.blocks import Section, Table
from roundoff.report.context import Context, pct

_FLAGS = [s for s in Status if s.value and s != Status.ON_BASE_PLANE]


def flag_shares(status: np.ndarray[Any, Any]) -> str:
    """The non-OK flags of a group with their shares.

    Parameters
    ----------
    status : ndarray of unsigned int

    Returns
    -------
    str
        E.g. "NO_REAL_SOLUTION 12.0%".
    """
    parts = []
    flags = np.asarray(status).astype(np.int64)
    for s in _FLAGS:
        share = float(np.mean((flags & int(s)) != 0))
        if share > 0:
            parts.append(f"{s.name} {100 * share:.1f}%")
    return ", ".join(parts) or "all OK"


def summary_table(table: pa.Table | Cols, command: str | None = None) -> Table:
    """The summary: family × precision × method.

    Cases; bits lost median / p99 / max (total losses included); no-answer share;
    ρ p99 away from the band; status disagreements (all, and outside the band);
    the flags raised.

    Parameters
    ----------
    table : pyarrow.Table or dict of ndarray
    command : str, optional
        The command that reproduces it.

    Returns
    -------
    Table
    """
    cols = columns(table)
    head = [
        "family",
        "precision",
        "method",
        "cases",
        "bits lost median",
        "p99",
        "max",
        "no answer",
        "ρ p99",
        "status ≠ truth",
        "of which outside the band",
        "flags raised",
    ]
    rows = []
    for (family, precision, method), idx in groups(cols, ["family", "precision", "method"]):
        bl, stt = cols["bits_lost"][idx], cols["status"][idx]
        real = cols["truth_status"][idx] == 0
        away = real & ~cols["in_band"][idx]
        wrong = stt != cols["truth_status"][idx]
        rows.append(
            [
                str(family),
                str(precision),
                str(method),
                str(idx.size),
                fmt(quantile(bl, 0.5)),
                fmt(quantile(bl, 0.99)),
                fmt(quantile(bl, 1.0)),
                pct(no_answer_share(cols, idx)),
                fmt(quantile(cols["rho"][idx][away], 0.99)) if away.any() else "—",
                str(int(wrong.sum())),
                str(int((wrong & ~cols["in_band"][idx]).sum())),
                flag_shares(stt),
            ]
        )
    return Table(head, rows, command=command)


def build(ctx: Context) -> list[Section]:
    """The summary section.

    Parameters
    ----------
    ctx : Context
        The measured table, families and advice.

    Returns
    -------
    list of Section
    """
    return [
        Section(
            "Summary by family",
            [
                "Bits lost count a case without an answer (where the exact problem has one) as "
                "P bits and leave out the cases judged by status; 'no answer' is the share of "
                "those total losses; 'status ≠ truth' counts every disagreement with the exact "
                "status, and the next column those outside the band (the evaluation's fault).",
                summary_table(ctx.cols),
            ],
        )
    ]
