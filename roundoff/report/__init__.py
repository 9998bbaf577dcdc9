"""The accuracy report: sections built from a results table, rendered as Markdown and as
one static HTML page (pure: returns text and PNG bytes; the CLI writes the files).

The parts: :mod:`roundoff.analysis.table` (reading the table), :mod:`.blocks` (Table, Figure,
Section), :mod:`.render` (Markdown, HTML), :mod:`.figures`, and one module per section in
:mod:`.sections`. :data:`SECTIONS` is the report: a new section is one function and one
entry there. Every number comes from the table (or the costs and fuzzing results the CLI
passes in); verdicts follow stated rules, never typed in.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import pyarrow as pa

from roundoff.analysis.multi import as_columns as multi_columns
from roundoff.analysis.table import columns, fmt
from roundoff.report.blocks import Figure, Section, Table
from roundoff.report.context import Context, drawing, resolve
from roundoff.report.plotting import plt_module as _plt
from roundoff.report.plotting import png as _png
from roundoff.report.render import to_html, to_markdown
from roundoff.report.sections import (
    claims,
    costs,
    families,
    fuzzing,
    intro,
    multistation,
    recommendation,
    rounding,
    summary,
    where_bits,
)
from roundoff.report.sections.families import draw_figures
from roundoff.report.sections.summary import summary_table

SectionBuilder = Callable[[Context], list[Section]]

#: The report, in order; the Cost section is the only one whose numbers vary by machine.
SECTIONS: list[SectionBuilder] = [
    intro.build,
    recommendation.build,
    claims.build,
    where_bits.build,
    summary.build,
    families.build,
    rounding.build,
    costs.build,
    fuzzing.build,
    multistation.build,
]


def build(
    table: pa.Table | Mapping[str, Any],
    families: Mapping[str, Any] | None = None,
    command: str = "roundoff report",
    *,
    ops: Mapping[str, Mapping[str, float]] | None = None,
    timings: Mapping[str, Mapping[str, float]] | None = None,
    found: Sequence[Mapping[str, Any]] = (),
    meta: Mapping[str, str] | None = None,
    figures: bool = True,
    progress: Callable[[int, int], None] | None = None,
    multi: pa.Table | Mapping[str, Any] | None = None,
) -> list[Section]:
    """All sections of the report.

    Parameters
    ----------
    table : pyarrow.Table or mapping
        A (localized) results table.
    families : mapping of str to Family, optional
    command : str
        The command that regenerates the report (printed in it).
    ops, timings : mapping, optional
        Operations and nanoseconds per solve by method and dtype.
    found : sequence of mapping
        Fuzzing findings (:func:`roundoff.harness.fuzz.replay_found`).
    meta : mapping of str to str, optional
        The page header.
    figures : bool
        Draw the figures.
    progress : callable, optional
        ``progress(done, total)`` after each section builder.
    multi : pyarrow.Table or mapping, optional
        The multi-station sweep (:func:`roundoff.harness.multi.run_multi`).

    Returns
    -------
    list of Section
    """
    ctx = Context(
        columns(table),
        families or {},
        command,
        ops or {},
        timings,
        found,
        meta or {},
        figures,
        None if multi is None else multi_columns(multi),
    )
    out: list[Section] = []
    # Log axes over values up to 2^53 and inf (no answer) overflow inside matplotlib's
    # transforms by design; the figures draw them in the top band.
    with np.errstate(all="ignore"), drawing(ctx):
        draw_figures(ctx)  # the most drawing: started before any section builds
        for i, builder in enumerate(SECTIONS, 1):
            out += builder(ctx)
            if progress:
                progress(i, len(SECTIONS))
        return resolve(ctx, out)


__all__ = [
    "SECTIONS",
    "Context",
    "Figure",
    "Section",
    "Table",
    "_plt",
    "_png",
    "build",
    "columns",
    "fmt",
    "summary_table",
    "to_html",
    "to_markdown",
]
