"""The report's figures (pure: return PNG bytes inside :class:`Figure` blocks).

One visual language for every figure: the paper's faithful evaluations in
blues and greens with solid lines, the baselines users write in browns and
greys with dashed lines, ours in reds with thick lines, user-supplied solvers
in purple dotted; the iterative ``lsq`` baseline gets its own panel so that it
never sets the others' scale. A case without an answer is drawn in a hatched
band at the top of an error axis ("no answer"), never at the floor; sweep
values of 0 sit at a marked left edge of a log axis.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.analysis.table import Cols, quantile, quantiles
from roundoff.core.dtypes import PRECISION_BITS
from roundoff.report.blocks import Figure
from roundoff.report.plotting import band, fixed_margins, plt_module, png, shared_legend

FAITHFUL = ("naive", "formula12", "manolakis", "kahan")
BASELINES = ("frame", "numpy_det", "lsq", "lsq_linear")
OURS = ("stable", "compensated", "certified")
#: The cost–accuracy figure's file.
COST_ACCURACY = "cost_accuracy.png"


def family_figure(family: str, kind: str) -> str:
    """The file of a family's figure: ``kind`` "sweep" (e_u and ρ along the sweep) or
    "heatmap" (bits lost over the area).

    Parameters
    ----------
    family : str
    kind : str

    Returns
    -------
    str
    """
    return f"{family}.png" if kind == "sweep" else f"{family}_{kind}.png"


def where_figure_name(precision: str) -> str:
    """The file of the where-the-bits-go figure of a precision.

    Parameters
    ----------
    precision : str

    Returns
    -------
    str
    """
    return f"where_{precision}.png"


_COLOURS = {
    "naive": "#1f4e9c",
    "formula12": "#3a8fd9",
    "manolakis": "#2a9d6f",
    "kahan": "#86c56a",
    "frame": "#8c5a2b",
    "numpy_det": "#777777",
    "lsq": "#b08d57",
    "lsq_linear": "#6b4f9e",
    "stable": "#d62728",
    "compensated": "#ff8c1a",
    "certified": "#111111",
}
#: Methods drawn in a panel of their own (iterative peers whose errors dwarf the rest).
OWN_PANEL = ("lsq", "lsq_linear")
_MARKERS = "osD^vP*Xh<>p"


def style(method: str) -> dict[str, Any]:
    """Colour, line style and width of a method in every figure.

    Parameters
    ----------
    method : str

    Returns
    -------
    dict
        Keyword arguments for matplotlib.
    """
    if method in FAITHFUL:
        return {"color": _COLOURS[method], "ls": "-", "lw": 1.3}
    if method in BASELINES:
        return {"color": _COLOURS[method], "ls": "--", "lw": 1.3}
    if method in OURS:
        return {"color": _COLOURS[method], "ls": "-", "lw": 2.4}
    return {"color": "#7b3fa0", "ls": ":", "lw": 1.8}


def _method_order(methods: Sequence[str]) -> list[str]:
    rank = {m: i for i, m in enumerate((*FAITHFUL, *BASELINES, *OURS))}
    return sorted(methods, key=lambda m: (rank.get(m, 99), m))


def _x_positions(values: Sequence[float]) -> tuple[npt.NDArray[np.float64], float | None]:
    """Sweep values on a log axis; 0 moved to a marked edge one decade below the rest."""
    v = np.asarray(values, dtype=np.float64)
    pos = v[v > 0]
    if not pos.size:
        return v, None
    edge = float(pos.min()) / 10.0 if (v == 0).any() else None
    return np.where(v == 0, edge if edge else 1.0, v), edge


def _plain_power(value: float, _pos: int) -> str:
    """A log axis' tick label as plain text: 1e-3, 1e0, 1e12."""
    mantissa, exponent = f"{value:.0e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def measured_against_truth(cols: Cols) -> bool:
    """Whether any row has an error measured against the truth (a finite or infinite
    e_u): a family judged by status alone (every e_u NaN) has no curve to draw.

    Parameters
    ----------
    cols : dict of str to ndarray
        Rows with an ``e_u`` column.

    Returns
    -------
    bool
    """
    return bool((~np.isnan(np.asarray(cols["e_u"], dtype=np.float64))).any())


def sweep_figure(cols: Cols, family: str, parameter: str) -> Figure | None:
    """e_u and ρ against the sweep parameter, one column per precision.

    Median line, band to p90, dotted max; a case without an answer counts as an
    infinite error and is drawn in the top band.

    It is long because each panel's axes, band and legend are set explicitly (no
    hidden matplotlib state between panels).

    Parameters
    ----------
    cols : dict of str to ndarray
        One family's rows.
    family, parameter : str

    Returns
    -------
    Figure or None
        None when there is nothing to draw.
    """
    values = sorted(set(cols["value"].tolist()))
    if len(values) < 2 or not any(v > 0 for v in values) or not measured_against_truth(cols):
        return None
    plt = plt_module()
    from matplotlib.ticker import FuncFormatter, NullLocator

    precisions = list(dict.fromkeys(cols["precision"].tolist()))
    methods = _method_order(list(dict.fromkeys(cols["method"].tolist())))
    main = [m for m in methods if m not in OWN_PANEL]
    extra = [m for m in methods if m in OWN_PANEL]
    rows = [("e_u", main, "e_u = err / (u S)"), ("rho", main, "ρ = e_u / max(κ, 1)")]
    rows += [("e_u", [m], f"{m}: e_u (own scale)") for m in extra]
    fig, axes = plt.subplots(
        len(rows),
        len(precisions),
        figsize=(4.4 * len(precisions), 3.0 * len(rows)),
        squeeze=False,
        sharex=True,
    )
    fixed_margins(fig)
    xs, edge = _x_positions(values)
    for j, precision in enumerate(precisions):
        top = 2.0 ** PRECISION_BITS.get(precision, 53.0)
        for r, (metric, drawn, label) in enumerate(rows):
            ax = axes[r][j]
            lost_any = False
            for m in drawn:
                sel = (cols["precision"] == precision) & (cols["method"] == m)
                if not sel.any():
                    continue
                vals, x_all = cols["value"][sel], cols[metric][sel].astype(np.float64)
                qs = np.array([quantiles(x_all[vals == v], (0.5, 0.9, 1.0)) for v in values])
                floor = 1e-3
                # inf (no answer) is drawn at the top band; NaN (judged by status) is a gap.
                qs = np.where(np.isinf(qs), top * 2, qs)
                lost_any |= bool((qs >= top * 2).any())
                st = style(m)
                # np.maximum, not np.fmax: fmax would draw a sweep value with no measured
                # error (NaN) at the floor, as if the method were exact there.
                qs = np.maximum(qs, floor)
                ax.plot(xs, qs[:, 0], label=m, **st)
                band(ax, xs, qs[:, 0], qs[:, 1], st["color"])
                ax.plot(xs, qs[:, 2], color=st["color"], ls=":", lw=0.8)
            ax.set_xscale("log")
            ax.set_yscale("log")
            # Minor ticks over some twenty decades, and mathtext tick labels, cost most
            # of the drawing time: no minor ticks, plain "1e-3" labels.
            for axis in (ax.xaxis, ax.yaxis):
                axis.set_minor_locator(NullLocator())
                axis.set_major_formatter(FuncFormatter(_plain_power))
            if metric == "e_u":
                ax.axhspan(top * 1.2, top * 4, color="#cccccc", alpha=0.5, hatch="//", lw=0)
                ax.text(
                    0.01,
                    0.97,
                    "no answer (total loss)",
                    transform=ax.transAxes,
                    fontsize=7,
                    va="top",
                )
                ax.set_ylim(1e-3, top * 4)
            else:
                ax.axhline(1.0, color="k", lw=0.6)
            if edge:
                ax.axvline(edge * 1.8, color="#999999", lw=0.6, ls="--")
            ax.grid(True, which="major", alpha=0.3)
            if r == 0:
                ax.set_title(f"{family} — {precision}", fontsize=10)
            if j == 0:
                ax.set_ylabel(label, fontsize=9)
            if r == len(rows) - 1:
                ax.set_xlabel(parameter + (" (0 at the left edge)" if edge else ""), fontsize=9)
            if j == 0 and r in (0, 2):
                ax.legend(fontsize=8, ncol=2, loc="lower right")
    return Figure(
        family_figure(family, "sweep"),
        f"{family}: e_u and ρ against {parameter} — line median, band to p90, dotted max; "
        "cases without an answer count as infinite and sit in the hatched top band"
        + (f"; {' and '.join(extra)}: each in a row of its own" if extra else "")
        + ".",
        png(fig, tight=False),
    )


def heatmap_figure(
    cols: Cols, family: str, stations: npt.NDArray[np.float64], extent: tuple[float, ...]
) -> Figure | None:
    """Bits lost per method over the family's acquisition grid, one row per precision.

    Parameters
    ----------
    cols : dict of str to ndarray
        One family's rows.
    family : str
    stations : ndarray, shape (3, 3)
        Marked on the map.
    extent : tuple of float
        (xmin, xmax, ymin, ymax) in the family's length unit.

    Returns
    -------
    Figure or None
    """
    methods = _method_order(
        [m for m in dict.fromkeys(cols["method"].tolist()) if m not in OWN_PANEL]
    )
    precisions = [p for p in ("float32", "float64") if (cols["precision"] == p).any()]
    n = int(cols["case_id"].max()) + 1
    side = round(np.sqrt(n))
    if side * side != n or not precisions:
        return None
    plt = plt_module()
    fig, axes = plt.subplots(
        len(precisions),
        len(methods),
        figsize=(2.4 * len(methods), 2.7 * len(precisions)),
        squeeze=False,
        constrained_layout=True,
    )
    for i, precision in enumerate(precisions):
        psel = cols["precision"] == precision
        # Colours span the answered cases; a case without an answer is drawn apart (red).
        answered = cols["bits_lost"][psel & ~cols["lost"]]
        vmax = max(1.0, float(np.nanmax(answered)) if np.isfinite(answered).any() else 1.0)
        cmap = plt.get_cmap("viridis").with_extremes(bad="#d62728")
        im = None
        for j, m in enumerate(methods):
            sel = psel & (cols["method"] == m)
            grid = np.full(n, np.nan)
            grid[cols["case_id"][sel].astype(int)] = np.where(
                cols["lost"][sel], np.nan, cols["bits_lost"][sel]
            )
            ax = axes[i][j]
            im = ax.imshow(
                grid.reshape(side, side),
                origin="lower",
                vmin=0,
                vmax=vmax,
                cmap=cmap,
                extent=extent,
            )
            ax.plot(stations[:, 0], stations[:, 1], "w^", ms=5, mec="k", mew=0.6)
            ax.set_title(f"{m} ({precision})", fontsize=8)
            ax.set_xticks([extent[0], 0, extent[1]])
            ax.set_yticks([extent[2], 0, extent[3]])
            ax.tick_params(labelsize=6)
            if i == len(precisions) - 1:
                ax.set_xlabel("x", fontsize=7)
            if j == 0:
                ax.set_ylabel("y", fontsize=7)
        fig.colorbar(im, ax=list(axes[i]), shrink=0.85, label=f"bits lost ({precision})")
    return Figure(
        family_figure(family, "heatmap"),
        f"{family}: bits lost over the acquisition area (x, y in the family's length unit; "
        "stations ▲); each row's colours span 0 to that precision's largest value among "
        "the answered cases; red: no answer (a total loss).",
        png(fig),
    )


def cost_accuracy_figure(points: Sequence[tuple[str, str, float, float, bool]]) -> Figure | None:
    """p99 bits lost (worst regime) against operations per solve, one panel per precision.

    Parameters
    ----------
    points : sequence of (str, str, float, float, bool)
        (precision, method, ops, p99 bits, on the Pareto front).

    Returns
    -------
    Figure or None
    """
    pts = [p for p in points if np.isfinite(p[2]) and np.isfinite(p[3])]
    if not pts:
        return None
    plt = plt_module()
    precisions = list(dict.fromkeys(p[0] for p in pts))
    methods = _method_order(list(dict.fromkeys(p[1] for p in pts)))
    # Hollow markers of distinct shapes: methods at the same point stay visible.
    marker = {m: _MARKERS[i % len(_MARKERS)] for i, m in enumerate(methods)}
    fig, axes = plt.subplots(
        1, len(precisions), figsize=(4.6 * len(precisions), 3.9), squeeze=False
    )
    fig.subplots_adjust(bottom=0.27, wspace=0.3)
    ops_all = [p[2] for p in pts]
    for j, precision in enumerate(precisions):
        ax = axes[0][j]
        mine = [p for p in pts if p[0] == precision]
        for _, m, ops, bits, _front in mine:
            st = style(m)
            ax.plot(ops, bits, marker[m], color=st["color"], mfc="none", mew=1.6, ms=8, label=m)
        front = sorted((p for p in mine if p[4]), key=lambda p: p[2])
        if front:
            ax.step([p[2] for p in front], [p[3] for p in front], where="post", color="k", lw=0.8)
        # Only the front is named on the plot (the legend names every method), each label
        # to the right of its point, alternately above and below: two members at about
        # the same cost do not print over each other; the axis leaves room on the right.
        for i, (_, m, ops, bits, _front) in enumerate(front):
            offset = (6, 6 if i % 2 == 0 else -13)
            ax.annotate(m, (ops, bits), fontsize=8, xytext=offset, textcoords="offset points")
        ax.set_xscale("log")
        ax.set_xlim(min(ops_all) / 1.6, max(ops_all) * 5)
        ax.set_xlabel("floating-point operations per solve (counted)", fontsize=8)
        ax.set_ylabel("p99 bits lost, worst regime", fontsize=8)
        ax.set_title(precision, fontsize=10)
        top = PRECISION_BITS.get(precision, 53.0)
        ax.set_ylim(-0.12 * top, top + 4)  # room for a label below a point at 0 bits
        ax.grid(True, alpha=0.3)
    shared_legend(fig, axes[0], methods, ncol=6)
    return Figure(
        COST_ACCURACY,
        "Cost against accuracy (Herbie-style): each evaluation's p99 bits lost in its worst "
        "regime against its counted operations per solve; the black steps join the Pareto "
        "front (no method is both cheaper and more accurate).",
        png(fig),
    )


#: The intermediates the where figure draws (its ``bits_<name>`` columns).
WHERE_DRAWN = ("D3", "D4", "B1", "B2", "foot", "height", "normal")
_DRAWN_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2")
WHERE_METHODS = ("naive", "formula12", "kahan", "stable")


def where_figure(cols: Cols, families: Sequence[str], precision: str = "float64") -> Figure | None:
    """Median bits lost by each intermediate against the distance to the singularity.

    Parameters
    ----------
    cols : dict of str to ndarray
        A localized table.
    families : sequence of str
        One row each (those with the "where_figure" role).
    precision : str

    Returns
    -------
    Figure or None
    """
    panels = [
        (f, m)
        for f in families
        for m in WHERE_METHODS
        if ((cols["family"] == f) & (cols["method"] == m) & (cols["precision"] == precision)).any()
    ]
    if not panels:
        return None
    plt = plt_module()
    fams = list(dict.fromkeys(f for f, _ in panels))
    width = len(WHERE_METHODS)
    fig, axes = plt.subplots(
        len(fams), width, figsize=(3.3 * width, 3.1 * len(fams)), squeeze=False, sharey=True
    )
    fig.subplots_adjust(hspace=0.5)
    for i, family in enumerate(fams):
        methods = [m for f, m in panels if f == family]
        for j in range(width):
            ax = axes[i][j]
            if j >= len(methods):
                ax.set_visible(False)
                continue
            m = methods[j]
            sel = (cols["family"] == family) & (cols["method"] == m)
            sel &= cols["precision"] == precision
            vals = cols["value"][sel]
            values = sorted(set(vals.tolist()))
            xs, edge = _x_positions(values)
            for k, name in enumerate(WHERE_DRAWN):
                y = cols[f"bits_{name}"][sel]
                if not np.isfinite(y).any():
                    continue
                med = [quantile(y[vals == v], 0.5) for v in values]
                ax.plot(xs, med, color=_DRAWN_COLOURS[k], lw=1.1, label=name)
            final = [quantile(cols["bits_lost"][sel][vals == v], 0.5) for v in values]
            ax.plot(xs, final, color="k", lw=2.2, label="answer")
            ax.set_xscale("log")
            if edge:
                ax.axvline(edge * 1.8, color="#999999", lw=0.6, ls="--")
            ax.grid(True, alpha=0.3)
            ax.set_title(f"{family} — {m}", fontsize=9)
            if j == 0:
                ax.set_ylabel(f"median bits lost ({precision})")
            ax.set_xlabel(str(cols["parameter"][sel][0]), fontsize=8)
    axes[0][0].legend(fontsize=8, ncol=2)
    return Figure(
        where_figure_name(precision),
        "Bits lost by each named intermediate (D3, D4, B1, B2 relative to their own exact "
        "values; foot, height and height·normal relative to S) and by the answer (black), "
        f"median over the cases of each sweep point, {precision}; a line hidden under the "
        "black one coincides with it. An intermediate's own loss is not its blame: the "
        "table's 'bits recovered' is.",
        png(fig),
    )
