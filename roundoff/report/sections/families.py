"""One subsection per family: what it contains, its table, its figures."""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.analysis.table import (
    Cols,
    fmt,
    groups,
    no_answer_share,
    quantile,
    quantile_cases,
    select,
    with_count,
)
from roundoff.report import figures
from roundoff.report.blocks import Block, Section, Table
from roundoff.report.context import Context, pct


def input_ranges(family: Any) -> str:
    """What a family's inputs span.

    Parameters
    ----------
    family : Family

    Returns
    -------
    str
        Its sweep, parameters and (from the first block of each sweep value,
        float64) the coordinates' and ranges' magnitudes.
    """
    sweep = family.sweep
    vals = ", ".join(f"{v:g}" for v in sweep.values)
    params = ", ".join(f"{k} = {v:g}" for k, v in family.parameters.items()) or "none"
    text = (
        f"Inputs: generator `{family.generator}` ({params}); sweep `{sweep.parameter}` over "
        f"{vals}; {family.instances} instances per value, seed {family.seed}, data dtypes "
        f"{', '.join(family.dtypes)}."
    )
    try:
        stations, ranges = [], []
        for index in range(len(sweep.values)):
            b = family.generate_block("float64", index, 0, min(family.instances, 50))
            stations.append(np.abs(b.stations).ravel())
            ranges.append(b.ranges.ravel())
        st, rg = np.concatenate(stations), np.concatenate(ranges)
        nz = st[st > 0]
        text += (
            f" |coordinates| from {fmt(float(nz.min()) if nz.size else 0.0)} to "
            f"{fmt(float(st.max()))}; ranges from {fmt(float(rg.min()))} to "
            f"{fmt(float(rg.max()))} (first 50 cases of each sweep value)."
        )
    except (ValueError, OverflowError):  # pragma: no cover - a user family that cannot sample
        pass
    return text


def family_table(cols: Cols, family: str) -> Table:
    """Per precision × method: cases, bits lost, no answers, ρ and status disagreements.

    Parameters
    ----------
    cols : dict of str to ndarray
        One family's rows.
    family : str

    Returns
    -------
    Table
    """
    rows = []
    for (precision, method), idx in groups(cols, ["precision", "method"]):
        real = cols["truth_status"][idx] == 0
        away = real & ~cols["in_band"][idx]
        wrong = (cols["status"][idx] != cols["truth_status"][idx]) & ~cols["in_band"][idx]
        rows.append(
            [
                str(precision),
                str(method),
                fmt(quantile(cols["bits_lost"][idx], 0.5)),
                _p99(cols["bits_lost"][idx]),
                pct(no_answer_share(cols, idx)),
                _p99(cols["rho"][idx][away]) if away.any() else "—",
                str(int(wrong.sum())),
            ]
        )
    return Table(
        [
            "precision",
            "method",
            "bits lost median",
            "p99",
            "no answer",
            "ρ p99 (away from the band)",
            "status wrong outside the band",
        ],
        rows,
    )


def _p99(x: Any) -> str:
    """A printed p99, with its count where it comes from fewer than P99_MIN_CASES values."""
    return with_count(fmt(quantile(x, 0.99)), quantile_cases(x))


def sweep_table(cols: Cols, family: str, precision: str) -> Table | None:
    """Median bits lost per sweep value (rows) and method (columns).

    Parameters
    ----------
    cols : dict of str to ndarray
        One family's rows.
    family, precision : str

    Returns
    -------
    Table or None
        None for a family without a sweep.
    """
    sel = cols["precision"] == precision
    if not sel.any():
        return None
    c = select(cols, sel)
    methods = list(dict.fromkeys(c["method"].tolist()))
    rows = []
    for v in sorted(set(c["value"].tolist())):
        vs = c["value"] == v
        rows.append(
            [f"{v:g}"]
            + [fmt(quantile(c["bits_lost"][vs & (c["method"] == m)], 0.5)) for m in methods]
        )
    return Table(
        [str(c["parameter"][0])] + methods,
        rows,
    )


def _heatmap_job(ctx: Context, family: str) -> tuple[Any, ...] | None:
    """The arguments of a family's heatmap (None for a family without a grid)."""
    fam = ctx.families.get(family)
    if fam is None:
        return None
    w = float(fam.parameters.get("half_width", 0.0))
    if not w:
        return None
    b = fam.generate_block("float64", 0, 0, 1)
    sel = ctx.family_rows(family)
    fcols = {k: ctx.cols[k][sel] for k in _HEATMAP_COLUMNS}
    return (fcols, family, b.stations[0], (-w, w, -w, w))


#: Said instead of a sweep figure where no case has an error to plot.
UNMEASURED = (
    "No figure: every case of this family is judged by its status alone (the truth "
    "has no solution to measure an error against), as the table's last column counts."
)

#: The columns each figure reads (all a worker process is sent).
_FIGURE_COLUMNS = ("value", "precision", "method", "e_u", "rho")
_HEATMAP_COLUMNS = ("method", "precision", "case_id", "bits_lost", "lost")


def _figure_jobs(ctx: Context) -> dict[tuple[str, str], tuple[Any, tuple[Any, ...]]]:
    """Every family's sweep figure and heatmap to draw, by (family, kind): the function
    and its arguments, the heatmaps (the slowest) first so that no process is left with
    one at the end."""
    cols = ctx.cols
    jobs: dict[tuple[str, str], tuple[Any, tuple[Any, ...]]] = {}
    heatmaps = ctx.with_role("heatmap")
    for family in ctx.family_names:
        if family in heatmaps and ctx.wants(figures.family_figure(family, "heatmap")):
            args = _heatmap_job(ctx, family)
            if args is not None:
                jobs[family, "heatmap"] = (figures.heatmap_figure, args)
        if not ctx.wants(figures.family_figure(family, "sweep")):
            continue
        sel = ctx.family_rows(family)
        fcols = {k: cols[k][sel] for k in _FIGURE_COLUMNS}
        if len(set(fcols["value"].tolist())) > 1 and figures.measured_against_truth(fcols):
            args = (fcols, family, str(cols["parameter"][sel][0]))
            jobs[family, "sweep"] = (figures.sweep_figure, args)
    return {k: jobs[k] for k in sorted(jobs, key=lambda key: key[1] != "heatmap")}


def draw_figures(ctx: Context) -> None:
    """Ask for every family figure now (:meth:`Context.draw`: on other processes while
    the sections before this one build, when the report has a pool).

    Parameters
    ----------
    ctx : Context
    """
    if ctx.figures and ctx.family_figures is None:
        ctx.family_figures = {k: ctx.draw(fn, *a) for k, (fn, a) in _figure_jobs(ctx).items()}


def build(ctx: Context) -> list[Section]:
    """One section per family: description, inputs, table, sweep and figures.

    Parameters
    ----------
    ctx : Context
        The measured table, families and advice.

    Returns
    -------
    list of Section
    """
    out = []
    cols = ctx.cols
    draw_figures(ctx)
    drawn = ctx.family_figures or {}
    for family in ctx.family_names:
        fcols = select(cols, ctx.family_rows(family))
        fam = ctx.families.get(family)
        blocks: list[Block] = []
        if fam is not None:
            blocks += [fam.description, f"Regime: {ctx.regime(family)}.", input_ranges(fam)]
        blocks.append(family_table(fcols, family))
        for kind in ("heatmap", "sweep"):
            f = drawn.get((family, kind))
            if f:
                blocks.append(f)
        if not figures.measured_against_truth(fcols):
            blocks.append(UNMEASURED)
        if len(set(fcols["value"].tolist())) > 1:
            for precision in dict.fromkeys(fcols["precision"].tolist()):
                t = sweep_table(fcols, family, precision)
                if t:
                    blocks += [f"Median bits lost per sweep value, {precision}:", t]
        out.append(Section(f"Family `{family}`", blocks, level=3))
    return [Section("Families", ["One subsection per family, in the order measured."])] + out
