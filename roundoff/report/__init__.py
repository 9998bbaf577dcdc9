"""The accuracy report: sections built from a results table, rendered as Markdown and as
one static HTML page (pure: returns text and PNG bytes; the CLI writes the files).

The parts: :mod:`roundoff.analysis.table` (reading the table), :mod:`.blocks` (Table, Figure,
Section), :mod:`.render` (Markdown, HTML), :mod:`.figures`, and one module per section in
:mod:`.sections`. :data:`SECTIONS` is the report: a new section is one function and one
entry there. Every number comes from the table (or the costs and fuzzing results the CLI
passes in); verdicts follow stated rules, never typed in.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from roundoff.analysis.multi import as_columns as multi_columns
from roundoff.analysis.table import columns, fmt
from roundoff.report.blocks import Figure, Section, Table
from roundoff.report.context import Context, drawing, resolve
from roundoff.report.drawn import prune
from roundoff.report.plotting import plt_module as _plt
from roundoff.report.plotting import png as _png
from roundoff.report.render import block_markdown, to_html, to_markdown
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


def builder_key(builder: SectionBuilder) -> str:
    """The name a section builder gives its blocks' ids: its module's.

    Parameters
    ----------
    builder : callable
        One of :data:`SECTIONS`.

    Returns
    -------
    str
        E.g. ``families``.
    """
    return builder.__module__.rsplit(".", 1)[-1]


#: Every section builder by its key (the first part of a block's id).
BUILDERS: dict[str, SectionBuilder] = {builder_key(b): b for b in SECTIONS}


def parse_id(block_id: str) -> tuple[str, int | str]:
    """A block id split into its builder's key and its table number or figure file stem.

    Parameters
    ----------
    block_id : str
        ``<builder>-<k>`` (the k-th table the builder makes) or ``<builder>-<stem>``
        (its figure ``<stem>.png``).

    Returns
    -------
    tuple
        (key, int k) for a table, (key, str stem) for a figure.

    Raises
    ------
    ValueError
        Where the builder is unknown.
    """
    key, _, rest = block_id.partition("-")
    if key not in BUILDERS or not rest:
        raise ValueError(
            f"no table or figure {block_id!r}: an id is <section>-<n> or <section>-<figure>, "
            f"section one of {', '.join(BUILDERS)}"
        )
    return (key, int(rest)) if rest.isdigit() else (key, rest)


def number_blocks(key: str, sections: Sequence[Section], reproduce: str | None) -> None:
    """Give one builder's tables and figures their ids (tables counted from 1 in order,
    figures by file stem) and, with ``reproduce``, the command ``<reproduce> <id>``.

    Parameters
    ----------
    key : str
        The builder's key.
    sections : sequence of Section
        What it built (figures resolved).
    reproduce : str, optional
        A command that prints one block given its id, e.g.
        ``roundoff report --from runs/default/full --only``.
    """
    k = 0
    for sec in sections:
        for b in sec.blocks:
            if isinstance(b, Table):
                k += 1
                b.id = f"{key}-{k}"
            elif isinstance(b, Figure):
                b.id = f"{key}-{b.name.rsplit('.', 1)[0]}"
            else:
                continue
            if reproduce is not None:
                b.command = f"{reproduce} {b.id}"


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
    reproduce: str | None = None,
    only: Collection[str] | None = None,
    pool: Executor | None = None,
    bounds: bool = True,
    store: Path | None = None,
) -> list[Section]:
    """All sections of the report (or those holding the blocks ``only`` names).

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
    reproduce : str, optional
        Each table's and figure's command is ``<reproduce> <its id>``
        (:func:`number_blocks`).
    only : collection of str, optional
        Block ids (:func:`parse_id`): only their builders run, and of the figures only
        those named are drawn. The ids are the same as in the whole report.
    pool : concurrent.futures.Executor, optional
        Workers to draw the figures on (default a pool of all cores of their own).
    bounds : bool
        Run the range truth's lower bound on its sample for the coverage table
        (:mod:`roundoff.report.bounds`; the quick report does not).
    store : Path, optional
        A folder where drawn figures are kept and looked up (:mod:`roundoff.report.drawn`;
        the report keeps them in its run, ``RUN/drawn``); default none: all are drawn.

    Returns
    -------
    list of Section
    """
    wanted = [parse_id(i) for i in only] if only is not None else None
    keys = [k for k in BUILDERS if wanted is None or k in {w[0] for w in wanted}]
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
    ctx.reproduce = reproduce
    ctx.bounds = bounds
    ctx.store = store
    if wanted is not None:
        ctx.only_figures = frozenset(f"{stem}.png" for _, stem in wanted if isinstance(stem, str))
    built: list[tuple[str, list[Section]]] = []
    # Log axes over values up to 2^53 and inf (no answer) overflow inside matplotlib's
    # transforms by design; the figures draw them in the top band.
    with np.errstate(all="ignore"), drawing(ctx, pool):
        if "families" in keys:
            draw_figures(ctx)  # the most drawing: started before any section builds
        for i, key in enumerate(keys, 1):
            built.append((key, BUILDERS[key](ctx)))
            if progress:
                progress(i, len(keys))
        out = resolve(ctx, [s for _, secs in built for s in secs])
    if store is not None and wanted is None and figures:
        prune(store, ctx.drawn_keys)
    for key, secs in built:
        number_blocks(key, secs, reproduce)
    return out


__all__ = [
    "BUILDERS",
    "SECTIONS",
    "Context",
    "Figure",
    "Section",
    "Table",
    "_plt",
    "_png",
    "block_markdown",
    "build",
    "builder_key",
    "columns",
    "fmt",
    "number_blocks",
    "parse_id",
    "summary_table",
    "to_html",
    "to_markdown",
]
