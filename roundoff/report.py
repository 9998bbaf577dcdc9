"""The accuracy report: sections built from a results table, rendered as Markdown
and as one self-contained HTML page (pure: returns text and PNG bytes; the CLI
writes the files).

Every number comes from the table (or from the costs and fuzzing results the
CLI measured and passes in); verdicts on the paper's claims are computed by
stated rules, never typed in.
"""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa

from roundoff import recommend
from roundoff.status import Status

SINGULAR_FAMILIES = ("near_plane", "needle", "cap", "both", "foot_near_edge", "far", "large")
HEATMAP_FAMILIES = ("paper_fig4a", "paper_fig4b")


Cols = dict[str, npt.NDArray[Any]]


def columns(table: pa.Table | Cols) -> Cols:
    """The table's columns as numpy arrays (a dict of columns passes through)."""
    if isinstance(table, dict):
        return table
    return {name: table.column(name).to_numpy(zero_copy_only=False) for name in table.column_names}


def select(cols: Cols, mask: npt.NDArray[np.bool_]) -> Cols:
    """The rows where ``mask`` holds."""
    return {k: v[mask] for k, v in cols.items()}


def _family_rows(cols: Cols, family: str) -> Cols | None:
    """The rows of one family, or None if it has none."""
    mask = cols["family"] == family
    return select(cols, mask) if mask.any() else None


def _q(x: npt.NDArray[Any], q: float) -> float:
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    return float(np.quantile(x, q)) if x.size else float("nan")


def fmt(x: float) -> str:
    """Three significant digits, scientific outside [0.01, 1e5)."""
    if not np.isfinite(x):
        return "—" if np.isnan(x) else ("inf" if x > 0 else "-inf")
    if x == 0 or 1e-2 <= abs(x) < 1e5:
        return f"{x:.3g}"
    return f"{x:.2e}"


# ---------------------------------------------------------------- blocks


@dataclass
class Table:
    header: list[str]
    rows: list[list[str]]


@dataclass
class Figure:
    name: str  # file name, e.g. "near_plane.png"
    caption: str
    png: bytes


@dataclass
class Section:
    title: str
    blocks: list[str | Table | Figure] = field(default_factory=list)


# ---------------------------------------------------------------- tables


def _groups(
    cols: Mapping[str, npt.NDArray[Any]],
    keys: Sequence[str],
    sel: npt.NDArray[np.bool_] | None = None,
) -> list[tuple[tuple[Any, ...], npt.NDArray[np.intp]]]:
    """Row indices per distinct key tuple, in order of first appearance."""
    idx_all = np.arange(len(cols[keys[0]])) if sel is None else np.flatnonzero(sel)
    codes = []
    uniques = []
    for k in keys:
        u, first, inv = np.unique(cols[k][idx_all], return_index=True, return_inverse=True)
        codes.append(inv.ravel())
        uniques.append((u, first))
    combined = np.zeros(idx_all.size, dtype=np.int64)
    for (u, _), c in zip(uniques, codes, strict=True):
        combined = combined * len(u) + c
    _, first, inv = np.unique(combined, return_index=True, return_inverse=True)
    out = []
    for g in np.argsort(first, kind="stable"):
        members = idx_all[inv.ravel() == g]
        row = members[0]
        out.append((tuple(cols[k][row] for k in keys), members))
    return out


_STATUS_NAMES = [s for s in Status if s.value]


def summary_table(table: pa.Table | Cols) -> Table:
    """family × precision × method → bits lost median / p99 / max, ρ p99, statuses."""
    cols = columns(table)
    head = [
        "family",
        "precision",
        "method",
        "cases",
        "bits lost median",
        "p99",
        "max",
        "ρ p99",
        "ρ max",
        "status ≠ truth",
    ] + [f"{s.name}" for s in _STATUS_NAMES]
    rows = []
    for (family, precision, method), idx in _groups(cols, ["family", "precision", "method"]):
        bl, rho, stt = cols["bits_lost"][idx], cols["rho"][idx], cols["status"][idx]
        shares = [f"{100 * np.mean((stt & int(s)) != 0):.1f}%" for s in _STATUS_NAMES]
        rows.append(
            [
                family,
                precision,
                method,
                str(idx.size),
                fmt(_q(bl, 0.5)),
                fmt(_q(bl, 0.99)),
                fmt(_q(bl, 1.0)),
                fmt(_q(rho, 0.99)),
                fmt(_q(rho, 1.0)),
                str(int(np.sum(stt != cols["truth_status"][idx]))),
                *shares,
            ]
        )
    return Table(head, rows)


def sweep_table(table: pa.Table | Cols, family: str, precision: str) -> Table | None:
    """Median bits lost per sweep value (rows) and method (columns)."""
    cols = columns(table)
    sel = (cols["family"] == family) & (cols["precision"] == precision)
    if not sel.any():
        return None
    cols = select(cols, sel)
    sel = np.ones(cols["family"].size, dtype=bool)
    methods = list(dict.fromkeys(cols["method"][sel].tolist()))
    values = list(dict.fromkeys(cols["value"][sel].tolist()))
    rows = []
    for v in values:
        vs = sel & (cols["value"] == v)
        rows.append(
            [f"{v:.0e}"]
            + [fmt(_q(cols["bits_lost"][vs & (cols["method"] == m)], 0.5)) for m in methods]
        )
    return Table([str(cols["parameter"][sel][0])] + methods, rows)


# ---------------------------------------------------------------- figures


def _png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return buf.getvalue()


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def sweep_figure(table: pa.Table | Cols, family: str) -> Figure | None:
    """e_u and ρ against the sweep parameter: median line, p90 band, max dotted;
    one panel per precision."""
    rows = _family_rows(columns(table), family)
    if rows is None:
        return None
    cols = rows
    values = np.array(sorted({v for v in cols["value"].tolist() if v > 0}))
    if values.size < 2:
        return None
    plt = _plt()
    precisions = list(dict.fromkeys(cols["precision"].tolist()))
    methods = list(dict.fromkeys(cols["method"].tolist()))
    fig, axes = plt.subplots(
        2, len(precisions), figsize=(4.2 * len(precisions), 6.4), squeeze=False, sharex=True
    )
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, precision in enumerate(precisions):
        for row, metric, label in ((0, "e_u", "e_u = err / (u S)"), (1, "rho", "ρ = e_u / κ")):
            ax = axes[row][j]
            for k, m in enumerate(methods):
                sel = (cols["precision"] == precision) & (cols["method"] == m)
                vals, x_all = cols["value"][sel], cols[metric][sel]
                med, p90, mx = [], [], []
                for v in values:
                    x = x_all[vals == v]
                    med.append(_q(x, 0.5))
                    p90.append(_q(x, 0.9))
                    mx.append(_q(x, 1.0))
                c = colours[k % len(colours)]
                floor = 1e-3
                ax.plot(values, np.fmax(med, floor), color=c, label=m)
                ax.fill_between(
                    values, np.fmax(med, floor), np.fmax(p90, floor), color=c, alpha=0.15
                )
                ax.plot(values, np.fmax(mx, floor), color=c, ls=":", lw=0.8)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.grid(True, which="major", alpha=0.3)
            if row == 0:
                ax.set_title(f"{family} — {precision}")
            if j == 0:
                ax.set_ylabel(label)
            if row == 1:
                ax.set_xlabel(str(cols["parameter"][0]))
                ax.axhline(1.0, color="k", lw=0.6)
    axes[0][0].legend(fontsize=7)
    return Figure(
        f"{family}.png",
        f"{family}: e_u (top) and ρ (bottom) against "
        f"{cols['parameter'][0]}; line median, band to p90, dotted max.",
        _png(fig),
    )


def heatmap_figure(table: pa.Table | Cols, family: str) -> Figure | None:
    """Bits lost per method over the acquisition grid, float32 and float64."""
    rows = _family_rows(columns(table), family)
    if rows is None:
        return None
    cols = rows
    methods = list(dict.fromkeys(cols["method"].tolist()))
    precisions = [p for p in ("float32", "float64") if (cols["precision"] == p).any()]
    n = int(cols["case_id"].max()) + 1
    side = round(np.sqrt(n))
    if side * side != n:
        return None
    plt = _plt()
    fig, axes = plt.subplots(
        len(precisions),
        len(methods),
        figsize=(2.3 * len(methods), 2.4 * len(precisions)),
        squeeze=False,
    )
    for i, precision in enumerate(precisions):
        vmax = {"float32": 24, "float64": 53}[precision]
        for j, m in enumerate(methods):
            sel = (cols["precision"] == precision) & (cols["method"] == m)
            grid = np.full(n, np.nan)
            grid[cols["case_id"][sel].astype(int)] = cols["bits_lost"][sel]
            ax = axes[i][j]
            im = ax.imshow(
                grid.reshape(side, side),
                origin="lower",
                vmin=0,
                vmax=vmax,
                cmap="viridis",
                extent=(-4000, 4000, -4000, 4000),
            )
            ax.set_title(f"{m}\n{precision}", fontsize=8)
            ax.tick_params(labelsize=6)
        fig.colorbar(im, ax=list(axes[i]), shrink=0.8, label="bits lost")
    return Figure(
        f"{family}_heatmap.png",
        f"{family}: bits lost over the acquisition area (x, y ∈ [-4000, 4000]).",
        _png(fig),
    )


# ---------------------------------------------------------------- claims


def _p99(cols: Mapping[str, npt.NDArray[Any]], family: str, precision: str, method: str) -> float:
    sel = (cols["family"] == family) & (cols["precision"] == precision) & (cols["method"] == method)
    return _q(cols["bits_lost"][sel], 0.99) if sel.any() else float("nan")


def _cite(found: Sequence[Any], family: str, precision: str, method: str) -> str:
    """The "where the bits go" verdict of one group, for a claims table."""
    from roundoff.where import find

    c = find(found, family, precision, method)
    return f"{method}: {c.brief()}" if c else f"{method}: no loss to localize"


def claim_kahan(table: pa.Table | Cols, found: Sequence[Any] = ()) -> tuple[str, Table]:
    """Claim: Kahan's factorizations reduce round-off near the singularities.

    Rule: per singularity family and precision, compare kahan's p99 bits lost
    with the better of naive and formula12; "holds" where kahan is at least
    0.5 bit better, "fails" where at least 0.5 bit worse, else "no difference".
    ``found``: :func:`roundoff.where.culprits`, cited per row when given.
    """
    cols = columns(table)
    rows, verdicts = [], []
    for family in ("near_plane", "needle", "cap", "both", "foot_near_edge", "paper_fig4b"):
        for precision in ("float32", "float64"):
            k = _p99(cols, family, precision, "kahan")
            base = min(
                _p99(cols, family, precision, "naive"), _p99(cols, family, precision, "formula12")
            )
            if not (np.isfinite(k) and np.isfinite(base)):
                continue
            d = base - k
            v = "holds" if d >= 0.5 else ("fails" if d <= -0.5 else "no difference")
            verdicts.append(v)
            row = [family, precision, fmt(k), fmt(base), f"{d:+.1f}", v]
            if found:
                row.append(_cite(found, family, precision, "kahan"))
            rows.append(row)
    n_hold = verdicts.count("holds")
    summary = (
        f"Measured verdict: the claim holds in {n_hold} of {len(verdicts)} "
        f"(family, precision) pairs, fails in {verdicts.count('fails')}, "
        f"makes no difference in {verdicts.count('no difference')}."
    )
    return summary, Table(
        [
            "family",
            "precision",
            "kahan p99 bits lost",
            "best of naive/formula12",
            "kahan gain (bits)",
            "verdict",
            *(["why: where kahan's bits go"] if found else []),
        ],
        rows,
    )


def claim_mixed(table: pa.Table | Cols, found: Sequence[Any] = ()) -> tuple[str, Table]:
    """Claim: float32 data evaluated in float64 gives fine results with any formulation.

    Rule: "fine" = p99 bits lost ≤ 1 (within rounding to float32) on a family.
    ``found``: :func:`roundoff.where.culprits`, cited for the worst family when given.
    """
    cols = columns(table)
    sel = cols["precision"] == "mixed"
    rows, bad = [], []
    for (method,), idx in _groups(cols, ["method"], sel):
        worst_family, worst = "", -1.0
        for family in dict.fromkeys(cols["family"][idx].tolist()):
            p = _q(cols["bits_lost"][idx][cols["family"][idx] == family], 0.99)
            if p > worst:
                worst, worst_family = p, family
            if p > 1.0:
                bad.append((method, family, p))
        row = [method, fmt(worst), worst_family, fmt(_q(cols["bits_lost"][idx], 1.0))]
        if found:
            row.append(_cite(found, worst_family, "mixed", str(method)) if worst > 1 else "—")
        rows.append(row)
    if not bad:
        summary = "Measured verdict: holds — every method's p99 bits lost is ≤ 1 on every family."
    else:
        fams = sorted({f"{m} on {f} ({p:.1f} bits)" for m, f, p in bad})
        summary = (
            "Measured verdict: holds only in part — p99 bits lost exceeds 1 for "
            + "; ".join(fams)
            + "."
        )
    return summary, Table(
        [
            "method",
            "worst p99 bits lost (mixed)",
            "on family",
            "max bits lost",
            *(["why: where the bits go there"] if found else []),
        ],
        rows,
    )


def stability_findings(table: pa.Table | Cols, found: Sequence[Any] = ()) -> tuple[str, Table]:
    """Where an evaluation's p99 ρ exceeds 10: its own fault, not the problem's
    (with ``found``, :func:`roundoff.where.culprits`, cited per row)."""
    cols = columns(table)
    rows = []
    for (family, precision, method), idx in _groups(cols, ["family", "precision", "method"]):
        if precision == "mixed":
            continue
        r = _q(cols["rho"][idx], 0.99)
        if np.isfinite(r) and r > 10:
            row = [family, precision, method, fmt(r), fmt(_q(cols["rho"][idx], 1.0))]
            if found:
                row.append(_cite(found, family, precision, method))
            rows.append(row)
    stable = sorted({m for m in dict.fromkeys(cols["method"].tolist())} - {r[2] for r in rows})
    text = (
        "Rule: an evaluation is at fault where its p99 ρ exceeds 10 (it loses more than the "
        "problem's conditioning explains). Methods never at fault on any family and "
        f"precision: {', '.join(stable) if stable else 'none'}."
    )
    header = ["family", "precision", "method", "p99 ρ", "max ρ"]
    return text, Table(header + (["where the bits go"] if found else []), rows)


# ---------------------------------------------------------------- where the bits go


def where_section(cols: Cols, found: Sequence[Any], figures: bool = True) -> Section:
    """The "where the bits go" section from a localized table (see :mod:`roundoff.where`)."""
    from roundoff import where

    sec = Section(
        "Where the bits go",
        [
            "Every answer is p± = foot ± height · normal, and formula (12) builds foot and "
            "height from D3, D4, B1, B2 (DESIGN §2). For every case the harness re-assembled "
            "the answer with one intermediate replaced by its exact value rounded to the "
            "compute dtype and measured the final error again (`roundoff.trace.localize`). "
            "A case's culprit is the intermediate whose fixing recovers the most bits (within "
            f"{where.TIE_BITS} bit a Cayley–Menger quantity is named before foot or height: "
            "the cause before the symptom).",
            f"Per family and evaluation, over the cases that lose at least {where.LOSS_BITS:g} "
            "bits: the culprits and the share of cases each is the culprit of; the median bits "
            "recovered by fixing each case's culprit alone; the median share 1 − e_u(fixed)/e_u "
            "of the error that removes; and the bits recovered by making D3, D4, B1, B2 exact "
            f"all at once. **Bold**: fixing one intermediate recovers at least "
            f"{where.EXPLAINS:.0%} of the median bits lost. Otherwise the verdict is: the four "
            "quantities together (correlated errors); none, when the loss is spread over "
            f"foot, height and normal and the median ρ ≤ {where.RHO_FAULT:g} (in units of the "
            "compute dtype: the problem's "
            "conditioning, not the evaluation's fault); formula (12) itself (with the "
            "quantities correctly rounded it still loses: its basis v1, v2 is nearly parallel); "
            "or spread. Groups with fewer than 20 losing cases (or 1%) are left out.",
        ],
    )
    if figures:
        f = where.where_figure(cols, "float64")
        if f:
            sec.blocks.append(f)
    for precision in ("float64", "float32", "mixed"):
        if any(c.precision == precision for c in found):
            sec.blocks += [f"**{precision}**", where.where_table(found, precision)]
    return sec


# ---------------------------------------------------------------- assembly


def build(
    table: pa.Table,
    descriptions: Mapping[str, str],
    command: str,
    costs: Mapping[str, Mapping[str, float]] | None = None,
    found: Sequence[Mapping[str, Any]] = (),
    figures: bool = True,
) -> list[Section]:
    """All sections of the report."""
    cols = columns(table)
    n_rows = cols["family"].size
    families = list(dict.fromkeys(cols["family"].tolist()))
    n_cases = len(set(zip(cols["family"].tolist(), cols["case_id"].tolist(), strict=True)))
    intro = Section(
        "roundoff accuracy report",
        [
            f"Generated by `{command}` from {n_rows} measurements on {n_cases} cases "
            f"({len(families)} families). Every number is measured; every verdict follows a stated "
            "rule applied to the measurements.",
            "Metrics (DESIGN §7): e_u = max over both branches of ‖p̂ − p*‖₂ / (u·S), p* the exact "
            "solution of the inputs as rounded to the data dtype, u = 2⁻²⁴ (float32 data) or 2⁻⁵³ "
            "(float64 data), S the largest coordinate magnitude; bits lost = log2(max(e_u, 1)); "
            "κ the componentwise condition number of the solution in the 12 inputs; "
            "ρ = e_u / κ the stability ratio (order 1 or below for a backward-stable "
            "evaluation; undefined where the exact problem has no real solution). "
            "Precisions: float32, float64, and mixed (float32 data evaluated in float64, "
            "errors in float32 units).",
        ],
    )
    sections = [intro]

    costs_by_method = {m: c.get("float64", float("nan")) for m, c in (costs or {}).items()}
    advice = recommend.advise(cols, costs_by_method or None)
    rec = Section(
        "Recommendation",
        [
            "Derived by `roundoff.recommend` from the table: accuracy first (p99 bits lost; within "
            f"{recommend.NOISE_BITS} bit the p99 ρ, then the worst case, decide), cost last. "
            "'overall' is the method whose worst regime is best.",
            Table(
                [
                    "precision",
                    "regime",
                    "use",
                    "p99 bits lost",
                    "worst",
                    "p99 ρ",
                    "runner-up",
                    "margin (bits)",
                    "cases",
                    "tie?",
                ],
                [
                    [
                        a.precision,
                        a.regime,
                        f"**{a.best}**",
                        f"{a.ranking[0].p99_bits:.1f}",
                        f"{a.ranking[0].max_bits:.1f}",
                        fmt(a.ranking[0].p99_rho),
                        a.ranking[1].method if len(a.ranking) > 1 else "—",
                        f"{a.margin_bits:.1f}",
                        str(a.ranking[0].cases),
                        "yes" if a.tie else "no",
                    ]
                    for a in advice
                ],
            ),
            "Evidence, line by line:",
            "\n".join(f"- {a.precision}, {a.regime}: {a.sentence()}" for a in advice),
        ],
    )
    sections.append(rec)

    # where imports this module's blocks: imported here, not at the top.
    from roundoff import where

    found_where = where.culprits(cols) if where.localized(cols) else []
    claims = Section("The paper's claims, measured")
    if found_where:
        claims.blocks.append(
            "Each verdict cites *Where the bits go* (below): the intermediate that "
            "dominates the loss and how many bits fixing it alone recovers."
        )
    s, t = claim_kahan(cols, found_where)
    claims.blocks += [
        "**Kahan's factorizations reduce round-off near the singularities** "
        "(Thomas & Ros 2005, Section V). Rule: kahan's p99 bits lost against the "
        "better of naive and formula12; ±0.5 bit counts as no difference.",
        s,
        t,
    ]
    s, t = claim_mixed(cols, found_where)
    claims.blocks += [
        "**Single-precision data evaluated in double precision gives fine results "
        "with any formulation.** Rule: p99 bits lost ≤ 1 in float32 units.",
        s,
        t,
    ]
    s, t = stability_findings(cols, found_where)
    claims.blocks += ["**What the paper does not say: where each evaluation is at fault.**", s, t]
    sections.append(claims)
    if found_where:
        sections.append(where_section(cols, found_where, figures))

    if costs:
        acc = {(a.precision, a.best) for a in advice}
        rows = [
            [
                m,
                fmt(c.get("float32", float("nan"))),
                fmt(c.get("float64", float("nan"))),
                ", ".join(sorted(p for p, b in acc if b == m)) or "—",
            ]
            for m, c in costs.items()
        ]
        sections.append(
            Section(
                "Cost",
                [
                    "Nanoseconds per solve on this machine (one core, batches of 2¹⁷ generic "
                    "cases, best of 3; timings vary from run to run, the accuracy numbers do not).",
                    Table(
                        ["method", "ns/solve float32", "ns/solve float64", "recommended for"], rows
                    ),
                ],
            )
        )

    summ = Section(
        "Summary by family",
        [
            "Status columns: share of cases with each flag; 'status ≠ truth' counts disagreements "
            "with the exact status (expected within rounding of a boundary).",
            summary_table(cols),
        ],
    )
    sections.append(summ)

    for family in families:
        fcols = select(cols, cols["family"] == family)
        sec = Section(f"Family `{family}`", [descriptions.get(family, "")])
        if figures and family in HEATMAP_FAMILIES:
            f = heatmap_figure(fcols, family)
            if f:
                sec.blocks.append(f)
        if figures:
            f = sweep_figure(fcols, family)
            if f:
                sec.blocks.append(f)
        fsel = cols["family"] == family
        if len(set(cols["value"][fsel].tolist())) > 1:
            for precision in dict.fromkeys(cols["precision"][fsel].tolist()):
                t2 = sweep_table(fcols, family, precision)
                if t2:
                    sec.blocks += [f"Median bits lost, {precision}:", t2]
        sections.append(sec)

    if found:
        rows = [
            [
                str(f["method"]),
                str(f["precision"]),
                f"{float(f['bits_lost']):.2f}",
                "`" + str(f["stations"]) + "`",
                "`" + str(f["ranges"]) + "`",
                str(f["file"]),
            ]
            for f in found
        ]
        sections.append(
            Section(
                "Worst cases found by fuzzing",
                [
                    "`roundoff fuzz` results in `cases/found/` (replay: `roundoff sweep --cases "
                    "cases/found`). The worst case per method and precision, exact hex floats:",
                    Table(["method", "precision", "bits lost", "stations", "ranges", "file"], rows),
                ],
            )
        )
    return sections


def to_markdown(sections: Sequence[Section], figure_dir: str = "figures") -> str:
    """The report as Markdown (figures referenced as files in ``figure_dir``)."""
    out: list[str] = []
    for i, sec in enumerate(sections):
        out += [("# " if i == 0 else "## ") + sec.title, ""]
        for b in sec.blocks:
            if isinstance(b, Table):
                out.append("| " + " | ".join(b.header) + " |")
                out.append("|" + "---|" * len(b.header))
                out += ["| " + " | ".join(r) + " |" for r in b.rows]
            elif isinstance(b, Figure):
                out.append(f"![{b.caption}]({figure_dir}/{b.name})")
                out += ["", f"*{b.caption}*"]
            else:
                out.append(b)
            out.append("")
    return "\n".join(out)


def _inline_md(text: str) -> str:
    t = html.escape(text)
    parts = t.split("`")
    t = "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))
    parts = t.split("**")
    return "".join(f"<b>{p}</b>" if i % 2 else p for i, p in enumerate(parts))


def to_html(sections: Sequence[Section]) -> str:
    """The report as one self-contained HTML page (figures embedded as data URIs)."""
    body: list[str] = []
    for i, sec in enumerate(sections):
        tag = "h1" if i == 0 else "h2"
        body.append(f"<{tag}>{_inline_md(sec.title)}</{tag}>")
        for b in sec.blocks:
            if isinstance(b, Table):
                head = "".join(f"<th>{_inline_md(h)}</th>" for h in b.header)
                rows = "".join(
                    "<tr>" + "".join(f"<td>{_inline_md(c)}</td>" for c in r) + "</tr>"
                    for r in b.rows
                )
                body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
            elif isinstance(b, Figure):
                data = base64.b64encode(b.png).decode("ascii")
                body.append(
                    f'<figure><img alt="{html.escape(b.caption)}" '
                    f'src="data:image/png;base64,{data}"><figcaption>'
                    f"{_inline_md(b.caption)}</figcaption></figure>"
                )
            elif b.startswith("- "):
                items = "".join(f"<li>{_inline_md(line[2:])}</li>" for line in b.splitlines())
                body.append(f"<ul>{items}</ul>")
            else:
                body.append(f"<p>{_inline_md(b)}</p>")
    style = (
        "body{font-family:sans-serif;max-width:1200px;margin:auto;padding:1em}"
        "table{border-collapse:collapse;font-size:12px;margin:0.5em 0}"
        "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}"
        "img{max-width:100%}code{font-size:11px}"
    )
    return (
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>roundoff accuracy report"
        f"</title><style>{style}</style></head><body>{''.join(body)}</body></html>\n"
    )
