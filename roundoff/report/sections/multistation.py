"""More than three stations: accuracy against each objective's exact minimizer,
efficiency against the Cramér–Rao bound, and the recommendation for n ≥ 4."""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.analysis import multi as am
from roundoff.analysis.table import fmt, groups, with_count
from roundoff.cases.multistation import load_multi_families
from roundoff.multi import get_multi_method
from roundoff.report.blocks import Figure, Section, Table
from roundoff.report.bounds import SAMPLE, bound_sample
from roundoff.report.context import Context
from roundoff.report.plotting import plt_module as _plt
from roundoff.report.plotting import png as _png
from roundoff.report.plotting import shared_legend
from roundoff.truth.side import SIDE_Z

#: The efficiency figure's file.
EFFICIENCY_FIGURE = "multi_efficiency.png"


def _accuracy_table(acc: list[dict[str, Any]], precision: str, methods: list[str]) -> Table:
    fams = list(dict.fromkeys(a["family"] for a in acc if a["precision"] == precision))
    by = {(a["family"], a["method"]): a for a in acc if a["precision"] == precision}
    rows = []
    for f in fams:
        row = [f]
        for m in methods:
            a = by.get((f, m))
            if a is None or not a["cases"]:
                row.append("—")
                continue
            lost = f" ({100 * a['lost']:.0f}% lost)" if a["lost"] >= 0.005 else ""
            other = a.get("other_minimum", 0.0)
            if other >= 0.0005:
                lost += f" ({100 * other:.1f}% other minimum)"
            row.append(f"{with_count(fmt(a['p99_eu']), a['cases'])}{lost}")
        rows.append(row)
    return Table(["family \\ p99 e_u", *methods], rows)


def _efficiency_table(eff: list[dict[str, Any]], precision: str, methods: list[str]) -> Table:
    keys = sorted({(e["n"], e["noise"]) for e in eff if e["precision"] == precision})
    by = {(e["n"], e["noise"], e["method"]): e for e in eff if e["precision"] == precision}
    rows = []
    for n, noise in keys:
        if noise <= 0:
            continue
        # The share of the whole block (a per_row solver sees a subsample of it).
        left = max(
            (
                e.get("ambiguous", 0.0)
                for k, e in by.items()
                if k[:2] == (n, noise) and not get_multi_method(k[2]).per_row
            ),
            default=0.0,
        )
        row = [str(n), f"{100 * noise:g}%", f"{100 * left:.1f}%"]
        for m in methods:
            e = by.get((n, noise, m))
            if e is None:
                row.append("—")
                continue
            short = f" ({100 * e['answered']:.0f}% answered)" if e["answered"] < 0.99 else ""
            row.append(f"{e['ratio']:.2f}{short}")
        rows.append(row)
    return Table(["n", "σ_r / array", "ambiguous (left out)", *methods], rows)


def _side_table(acc: list[dict[str, Any]], precision: str, methods: list[str]) -> Table:
    """Per family: the share the truth finds ambiguous, and each solver's side flag
    misses / false alarms (shares of the ambiguous / identifiable cases)."""
    rows = []
    for f in dict.fromkeys(a["family"] for a in acc if a["precision"] == precision):
        by = {a["method"]: a for a in acc if a["precision"] == precision and a["family"] == f}
        # Over the whole family (a per_row solver sees a subsample of it).
        whole = [a for m, a in by.items() if not get_multi_method(m).per_row]
        amb = max((a.get("ambiguous", 0.0) for a in whole), default=0.0)
        row = [f, f"{100 * amb:.1f}%"]
        for m in methods:
            a = by.get(m)
            row.append(
                "—"
                if a is None or not a["cases"]
                else f"{100 * a['side_missed']:.1f}% / {100 * a['side_false']:.1f}%"
            )
        rows.append(row)
    return Table(["family", "ambiguous", *methods], rows)


def _side_section(acc: list[dict[str, Any]], precisions: list[str], methods: list[str]) -> Section:
    lead = (
        "Where the stations are nearly in one plane, the range minima on its two sides may "
        "explain the ranges equally well at the family's noise: the truth's side test "
        "([docs](docs:multistation.md#the-side-the-data-cannot-tell): the two χ² "
        f"differ by less than {SIDE_Z:g} standard deviations of their difference) then "
        "says AMBIGUOUS_SIDE. 'ambiguous' is the share of the cases where it does; each "
        "solver's cell is its misses (one answer where the truth has two candidates, as "
        "a share of the ambiguous cases) / false alarms (two where the truth has one, as "
        "a share of the others), over the cases it answered. A sound solver has the side "
        f"right on at least {100 * am.SIDE_AGREE:.0f}% of each family's answered cases."
    )
    blocks: list[Any] = [lead]
    for p in precisions:
        blocks += [f"**{p}**", _side_table(acc, p, methods)]
    return Section("The side the data cannot tell", blocks, level=3)


def _where_table(cols: Any, precisions: list[str]) -> Table:
    where = am.sound_where(cols)
    fams = list(dict.fromkeys(f for f, _ in where))
    rows = [[f, *(", ".join(where.get((f, p), [])) or "none" for p in precisions)] for f in fams]
    return Table(["family", *precisions], rows)


def _efficiency_figure(eff: list[dict[str, Any]], methods: list[str]) -> Figure:
    plt = _plt()
    ns = sorted({e["n"] for e in eff})
    fig, axes = plt.subplots(1, len(ns), figsize=(3.2 * len(ns), 3.0), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, n in zip(axes, ns, strict=True):
        for m in methods:
            pts = sorted(
                (e["noise"], e["ratio"])
                for e in eff
                if e["n"] == n
                and e["method"] == m
                and e["precision"] == "float64"
                and e["noise"] > 0
                and np.isfinite(e["ratio"])
            )
            if pts:
                x, y = zip(*pts, strict=True)
                ax.plot(x, y, marker="o", ms=3, label=m)
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"n = {n}")
        ax.set_xlabel("σ_r / array size")
    axes[0].set_ylabel("RMSE / CRB")
    fig.subplots_adjust(bottom=0.32)
    shared_legend(fig, axes, methods, ncol=7)
    return Figure(
        EFFICIENCY_FIGURE,
        f"RMSE over the Cramér–Rao bound against range noise, family {am.NOISE_FAMILY}, "
        "float64 (1 is the bound; RMSE over the answered cases).",
        _png(fig),
    )


def _ranking(advice: am.MultiAdvice) -> Table:
    rows = []
    for i, s in enumerate(advice.scores, 1):
        m = get_multi_method(s.method)
        rows.append(
            [
                str(i),
                s.method,
                m.objectives[0],
                "yes" if s.sound else "no",
                with_count(f"{s.worst_p99_bits:.1f} ({s.worst_family})", s.worst_cases),
                f"{100 * s.worst_side:.1f}% ({s.side_family})",
                "yes" if s.efficient else f"no: {s.inefficient}",
                fmt(s.worst_ratio),
                ["closed form", "iterative", "per case (Python)"][s.cost_class],
            ]
        )
    return Table(
        [
            "rank",
            "solver",
            "objective",
            "sound",
            "worst p99 bits lost (family)",
            "side flag wrong, worst (family)",
            "efficient",
            "worst RMSE/CRB",
            "cost class",
        ],
        rows,
    )


def _confirmed(c: dict[str, Any], bounds: dict[tuple[str, str], dict[str, Any]]) -> str:
    b = bounds.get((c["family"], c["data"]))
    if c["objective"] == "squared":
        return "global by construction"
    if c["objective"] != "range" or b is None:
        return "—"
    return f"{b['confirmed']} of {b['answered']}"


def _coverage_section(cols: Any, bounds: dict[tuple[str, str], dict[str, Any]]) -> Section:
    """The truth's coverage: per family, data dtype and objective, how many cases the
    exact truth answered, why the others have no answer, and on how many of a sample the
    lower bound confirms the range truth global."""
    rows = [
        [
            c["family"],
            c["data"],
            c["objective"],
            str(c["cases"]),
            f"{c['answered']} ({100 * c['answered'] / max(c['cases'], 1):.1f}%)",
            str(c["not_converged"]),
            str(c["no_unique"]),
            str(c["other"]),
            _confirmed(c, bounds),
        ]
        for c in am.truth_coverage(cols)
    ]
    table = Table(
        [
            "family",
            "data",
            "objective",
            "cases",
            "answered",
            "no certified minimizer (NOT_CONVERGED)",
            "no unique minimizer (collinear; coplanar for the linear systems)",
            "other no-answer flags",
            "minimum confirmed global (lower bound, sample)",
        ],
        rows,
    )
    lead = (
        "Every number below is measured where the truth answers; here is where it does. "
        "A case without an answer is judged by status only and never enters a p99 or an "
        "RMSE. NOT_CONVERGED counts the cases where no start, the solvers' answers "
        "included, reached a certified minimizer "
        "([the range truth](docs:multistation.md#the-range-truth)). The range truth's "
        "global claim is over the starts tried; the rigorous lower bound (interval "
        "branch and bound, same page) was run on "
        f"{SAMPLE}: the last column counts the answered ones whose minimum it confirms "
        "as the global one, to within 1e-8 of its value (— where it was not run: the "
        "quick report, or a family of a user's folder)."
    )
    return Section("Where the truth answers", [lead, table], level=3)


def _intro(cols: Any) -> str:
    cases = int(np.unique(np.char.add(cols["family"].astype(str), cols["case"].astype(str))).size)
    return (
        "With more than three stations the position is a least-squares estimate "
        "([docs/multistation.md](docs:multistation.md)). Each "
        "solver is measured twice: **numerically**, e_u against the exact minimizer of *its "
        "own* objective for the same noisy, rounded ranges "
        "(`roundoff.truth.multilaterate`: squared-range least squares exactly and globally "
        "from an integer degree-7 secular polynomial; range least squares by integer "
        "Newton, certified locally, the lowest certified minimum from its own starts and "
        "every solver's answers ([the range truth](docs:multistation.md#the-range-truth)); "
        "the linearized systems exactly; `best_triple` against "
        "the exact trilateration of the triple it chose), and **statistically**, its RMSE "
        "against the true point over the Cramér–Rao bound √tr(J⁻¹), J = Σuᵢuᵢᵀ/σ² "
        "(Patwari et al. 2005). Failures follow the same semantics as above: no answer "
        "where the exact problem has one is a total loss (e_u = ∞, all bits lost); the "
        "rules are in `roundoff.metrics.multistation` and `roundoff.analysis.multi`, "
        f"written before the results were read. {cases} distinct cases, "
        f"{len(cols['method'])} solver runs; `scipy` (one case at a time in Python) on "
        "the first 20 cases of each block (in flat valleys its MINPACK reads past its "
        "Jacobian, so a rerun can differ there in a last digit: "
        "[docs/reproducibility.md](docs:reproducibility.md#the-evaluations-under-study))."
    )


def _accuracy_section(acc: list[dict[str, Any]], precision: str, methods: list[str]) -> Section:
    return Section(
        f"Accuracy against the exact minimizer, {precision}",
        [
            "p99 of e_u = err / (u·S) over all n and sweep values of each family "
            "(total losses count as ∞; the share lost in parentheses). Range least "
            "squares has local minima: a solver that ended at a certified local "
            "minimum other than the truth's global one is measured against that "
            "minimum, and the share is given as 'other minimum' (a global failure, "
            "which the efficiency table sees; the truth's global claim is over the starts "
            "it tries, every solver's answers among them).",
            _accuracy_table(acc, precision, methods),
        ],
        level=3,
    )


def _bound_jobs(ctx: Context, cols: Any) -> dict[tuple[str, str], Any]:
    """The lower bound's sample of every (shipped family, data dtype) of the sweep,
    started on the report's workers (they run while the other sections build)."""
    data = np.where(cols["precision"] == "float64", "float64", "float32")
    keys = sorted({(str(f), str(d)) for f, d in zip(cols["family"], data, strict=True)})
    known = set(load_multi_families()) if ctx.bounds else set()
    return {k: ctx.compute(bound_sample, *k) for k in keys if k[0] in known}


def build(ctx: Context) -> list[Section]:
    """The multi-station section (empty when no multi-station sweep was run).

    Parameters
    ----------
    ctx : Context
        ``ctx.multi`` holds the multi-station table's columns.

    Returns
    -------
    list of Section
    """
    if ctx.multi is None or not len(ctx.multi.get("method", [])):
        return []
    cols = ctx.multi
    acc = am.accuracy(cols)
    eff = am.efficiency(cols)
    advice = am.advise(cols)
    methods = list(dict.fromkeys(cols["method"].tolist()))
    precisions = list(dict.fromkeys(cols["precision"].tolist()))
    blocks: list[Any] = [_intro(cols), *(f"**{a.sentence()}**" for a in advice)]
    out = [Section("More than three stations (least squares)", blocks)]
    jobs = _bound_jobs(ctx, cols)
    for a in advice:
        out.append(Section(f"Ranking for n ≥ 4, {a.precision}", [_ranking(a)], level=3))
    out += [_accuracy_section(acc, p, methods) for p in precisions]
    out.append(_side_section(acc, precisions, methods))
    out.append(
        Section(
            "Where each solver is sound",
            [
                "Per family and precision, the solvers whose p99 bits lost stay within "
                "max(half the precision's bits, the best least-squares solver's + 2) there "
                "(rule 1 of `roundoff.analysis.multi`).",
                _where_table(cols, precisions),
            ],
            level=3,
        )
    )
    eff_blocks: list[Any] = [
        f"Family `{am.NOISE_FAMILY}` (the UWB room), per station count and range "
        "noise; 1.00 is the bound. RMSE over the answered cases whose side is "
        "identifiable, over the RMS of their per-case bound; the share left out as "
        "ambiguous (the truth's side test) is in its own column.",
        _below_one(eff, cols),
    ]
    for precision in [
        p for p in ("float32", "mixed", "float64") if any(e["precision"] == p for e in eff)
    ]:
        eff_blocks += [f"**{precision}**", _efficiency_table(eff, precision, methods)]
    if ctx.wants(EFFICIENCY_FIGURE):
        fig = ctx.draw(_efficiency_figure, eff, methods)
        if fig:
            eff_blocks.append(fig)
    out.append(Section("Statistical efficiency (RMSE / Cramér–Rao bound)", eff_blocks, level=3))
    bounds = {k: job() for k, job in jobs.items()}
    out.insert(1, _coverage_section(cols, bounds))
    return out


#: The share of a block's largest per-case bounds whose weight :func:`_below_one` states.
_TOP_SHARE = 0.01


def _below_one(eff: list[dict[str, Any]], cols: Any) -> str:
    """What a ratio below 1 means, with this table's counts: how many cells, the sampling
    error their case counts allow, and how uneven the per-case bounds of a block are."""
    cells = [e for e in eff if e["noise"] > 0 and np.isfinite(e["ratio"])]
    below = sum(e["ratio"] < 1.0 for e in cells)
    shares, counts = [], []
    sel = (cols["family"] == am.NOISE_FAMILY) & (cols["value"] > 0)
    for _, idx in groups(cols, ["n", "value", "precision", "method"], sel):
        counts.append(int(np.isfinite(cols["err_true"][idx]).sum()))
        b = cols["crb"][idx]
        b2 = np.sort(b[np.isfinite(b)] ** 2)[::-1]
        if b2.size >= 1 / _TOP_SHARE and b2.sum() > 0:
            top = max(1, round(_TOP_SHARE * b2.size))
            shares.append(float(b2[:top].sum() / b2.sum()))
    text = (
        f"{below} of {len(cells)} cells read below 1. The bound holds for unbiased "
        "estimators only: below 1 is a solver that is biased there, or a cell with too few "
        "cases, not one that beats the bound."
    )
    if counts and min(counts) > 0:
        lo, hi = min(counts), max(counts)
        text += (
            f" A cell has {lo}–{hi} answered cases, so its RMSE has a sampling error of "
            f"about 1/√(2N) = {100 / np.sqrt(2 * hi):.0f}–{100 / np.sqrt(2 * lo):.0f}%."
        )
    if shares:
        text += (
            f" The per-case bounds of a block are uneven: its largest {100 * _TOP_SHARE:g}% "
            f"carry {100 * min(shares):.0f}–{100 * max(shares):.0f}% of Σ CRB² (median "
            f"{100 * float(np.median(shares)):.0f}%), so a few near-singular cases weigh on "
            "the RMS bound of some cells. Compare solvers within a cell."
        )
    return text
