"""The paper's claims, measured, and where each evaluation is at fault."""

from __future__ import annotations

import numpy as np

from roundoff.analysis.table import (
    equal,
    fmt,
    fmt_beyond,
    groups,
    quantile,
    quantile_cases,
    with_count,
)
from roundoff.core.dtypes import PRECISION_BITS
from roundoff.localize import culprits as where
from roundoff.report.blocks import Block, Section, Table
from roundoff.report.context import Context, pct

#: An evaluation that keeps fewer than this many of the precision's bits at p99 (about two
#: decimal digits) has lost (nearly) everything: a difference between two such is no gain.
TOTAL_LOSS_MARGIN = 8.0
#: A claim's difference below this many bits is no difference.
DIFFERENCE_BITS = 0.5
#: Above this p99 ρ (away from a status boundary) the evaluation, not the problem, is at fault.
RHO_AT_FAULT = 10.0


def cite(ctx: Context, family: str, precision: str, method: str) -> str:
    """The where-the-bits-go verdict of one group, or why there is none.

    Parameters
    ----------
    ctx : Context
    family, precision, method : str
        The group.

    Returns
    -------
    str
    """
    c = where.find(ctx.culprits, family, precision, method)
    if c is not None:
        return f"{method}: {c.brief()}"
    cols = ctx.cols
    idx = ctx.rows(family, precision, method)
    answered = np.isfinite(cols["e_u"][idx].astype(np.float64))
    losing = int((answered & (cols["bits_lost"][idx] >= where.LOSS_BITS)).sum())
    lost = int(cols["lost"][idx].sum())
    if not where.localized(cols):
        return f"{method}: not localized (run with --localize)"
    return (
        f"{method}: {losing} answered cases lose ≥ {where.LOSS_BITS:g} bits (too few to "
        f"localize); {lost} cases without an answer"
    )


def kahan_claim(ctx: Context) -> tuple[str, Table]:
    """Kahan's factorizations reduce round-off near the singularities (Thomas & Ros 2005, §V).

    kahan's p99 bits lost against the better of naive and formula12, on the
    families with the "kahan_claim" role.

    It is long because the verdict has four outcomes (holds, fails, both fail,
    no difference) and each needs its own reason in the table.

    Parameters
    ----------
    ctx : Context

    Returns
    -------
    tuple of (str, Table)
        The verdict and its evidence.
    """
    rows, verdicts = [], []
    for family in ctx.with_role("kahan_claim"):
        for precision in ("float32", "float64"):
            k = ctx.p99_bits(family, precision, "kahan")
            nv = ctx.p99_bits(family, precision, "naive")
            f12 = ctx.p99_bits(family, precision, "formula12")
            if not (np.isfinite(k) and np.isfinite(nv) and np.isfinite(f12)):
                continue
            base_name = "naive" if nv <= f12 else "formula12"
            base = min(nv, f12)
            P = PRECISION_BITS[precision]
            d = base - k
            if k >= P - TOTAL_LOSS_MARGIN and base >= P - TOTAL_LOSS_MARGIN:
                v = "both fail"
            elif d >= DIFFERENCE_BITS:
                v = "holds"
            elif d <= -DIFFERENCE_BITS:
                v = "fails"
            else:
                v = "no difference"
            rk = ctx.p99_rho(family, precision, "kahan")
            rb = ctx.p99_rho(family, precision, base_name)
            if v in ("holds", "fails", "no difference") and rk <= RHO_AT_FAULT >= rb:
                v += " (both within the problem's conditioning)"
            verdicts.append(v.split(" (")[0])
            rows.append(
                [
                    family,
                    precision,
                    with_count(f"{k:.1f}", _bits_cases(ctx, family, precision, "kahan")),
                    _lost_cell(*ctx.lost_shares(family, precision, "kahan")),
                    fmt(rk),
                    with_count(
                        f"{base:.1f} ({base_name})",
                        _bits_cases(ctx, family, precision, base_name),
                    ),
                    fmt(rb),
                    f"{d:+.1f}",
                    v,
                    cite(ctx, family, precision, "kahan"),
                ]
            )
    summary = (
        f"Measured verdict: the claim holds in {verdicts.count('holds')} of {len(verdicts)} "
        f"(family, precision) pairs, fails in {verdicts.count('fails')}, makes no difference "
        f"in {verdicts.count('no difference')}, and both sides lose (nearly) every bit in "
        f"{verdicts.count('both fail')}."
    )
    table = Table(
        [
            "family",
            "precision",
            "kahan p99 bits lost",
            "kahan no answer",
            "kahan p99 ρ (away from the band)",
            "better of naive / formula12",
            "its p99 ρ (away from the band)",
            "kahan gain (bits)",
            "verdict",
            "why: where kahan's bits go",
        ],
        rows,
    )
    return summary, table


def _bits_cases(ctx: Context, family: str, precision: str, method: str) -> int:
    """The cases :meth:`Context.p99_bits` reads for one group."""
    return quantile_cases(ctx.cols["bits_lost"][ctx.rows(family, precision, method)])


def _lost_cell(lost: float, in_band: float) -> str:
    """A no-answer share, with how much of it is within the band (where the ρ columns,
    away from the band, do not see it)."""
    if not lost > 0 or not in_band > 0:
        return pct(lost)
    where = "all" if in_band == lost else pct(in_band)
    return f"{pct(lost)} ({where} in the band)"


def mixed_claim(ctx: Context) -> tuple[str, Table]:
    """Single-precision data evaluated in double precision gives fine results with any formulation.

    Parameters
    ----------
    ctx : Context

    Returns
    -------
    tuple of (str, Table)
        The verdict (p99 bits lost ≤ 1 in float32 units on every family?) and its
        evidence.
    """
    cols = ctx.cols
    rows, bad = [], []
    for (method,), idx in ctx.group_rows(["method"], equal(cols["precision"], "mixed")):
        worst_family, worst, worst_n = "", -1.0, 0
        for (family,), fidx in groups(cols, ["family"], idx):
            p = quantile(cols["bits_lost"][fidx], 0.99)
            if np.isfinite(p) and p > worst:
                worst, worst_family, worst_n = p, family, quantile_cases(cols["bits_lost"][fidx])
            if np.isfinite(p) and p > 1.0:
                bad.append((method, family, p))
        lost = cols["lost"][idx][cols["truth_status"][idx] == 0]
        rows.append(
            [
                str(method),
                with_count(fmt_beyond(worst, 1.0, 1), worst_n),
                worst_family,
                pct(float(lost.mean()) if lost.size else float("nan")),
                cite(ctx, worst_family, "mixed", str(method)) if worst > 1 else "—",
            ]
        )
    if not bad:
        summary = "Measured verdict: holds — every method's p99 bits lost is ≤ 1 on every family."
    else:
        fams = sorted({f"{m} on {f} ({fmt_beyond(p, 1.0, 1)} bits)" for m, f, p in bad})
        summary = "Measured verdict: holds only in part — p99 bits lost exceeds 1 for " + (
            "; ".join(fams) + "."
        )
    table = Table(
        ["method", "worst p99 bits lost (mixed)", "on family", "no answer (all families)", "why"],
        rows,
    )
    return summary, table


def at_fault(ctx: Context) -> tuple[str, Table]:
    """Where an evaluation's p99 ρ exceeds RHO_AT_FAULT: its own fault, not the problem's.

    ρ over the cases away from a status boundary, a lost one counting as inf.

    Parameters
    ----------
    ctx : Context

    Returns
    -------
    tuple of (str, Table)
    """
    rows = []
    faulty = set()
    for family, precision, method in ctx.index:
        if precision == "mixed":
            continue
        r = ctx.p99_rho(family, precision, method)
        if (np.isfinite(r) and r <= RHO_AT_FAULT) or np.isnan(r):
            continue
        faulty.add(method)
        rows.append(
            [
                family,
                precision,
                method,
                fmt_beyond(r, RHO_AT_FAULT),
                pct(ctx.lost_share(family, precision, method)),
                cite(ctx, family, precision, method),
            ]
        )
    methods = sorted({m for _, p, m in ctx.index if p != "mixed"})
    never = [m for m in methods if m not in faulty]
    text = (
        f"Rule: an evaluation is at fault on a family where its p99 ρ over the cases away from a "
        f"status boundary exceeds {RHO_AT_FAULT:g} (a case without an answer counts as ρ = inf). "
        f"Measured over all {len(ctx.family_names)} families in float32 and float64: never at "
        f"fault — {', '.join(never) if never else 'none'}."
    )
    return text, Table(
        ["family", "precision", "method", "p99 ρ (away from the band)", "no answer", "where"],
        rows,
    )


def build(ctx: Context) -> list[Section]:
    """The section on the paper's claims, each with its verdict and evidence.

    Parameters
    ----------
    ctx : Context
        The measured table, families and advice.

    Returns
    -------
    list of Section
    """
    blocks: list[Block] = []
    if ctx.culprits:
        blocks.append(
            "Each verdict cites *Where the bits go* (below): the intermediate that dominates "
            "the loss and how many bits fixing it alone recovers."
        )
    s, t = kahan_claim(ctx)
    blocks += [
        "**Kahan's factorizations reduce round-off near the singularities** (Thomas & Ros "
        f"2005, Section V). Rule: kahan's p99 bits lost (total losses included) against the "
        f"better of naive and formula12; a gain within ±{DIFFERENCE_BITS:g} bit is no "
        f"difference; where both keep fewer than {TOTAL_LOSS_MARGIN:g} of the P bits (lose at "
        f"least P − {TOTAL_LOSS_MARGIN:g}) the verdict is 'both fail'; p99 ρ beside each tells "
        "the problem's conditioning from the method's.",
        s,
        t,
    ]
    s, t = mixed_claim(ctx)
    blocks += [
        "**Single-precision data evaluated in double precision gives fine results with any "
        "formulation.** Rule: p99 bits lost ≤ 1 in float32 units, total losses included.",
        s,
        t,
    ]
    s, t = at_fault(ctx)
    blocks += ["**What the paper does not say: where each evaluation is at fault.**", s, t]
    return [Section("The paper's claims, measured", blocks)]
