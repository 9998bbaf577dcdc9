"""Which evaluation to use, derived from a results table — never hand-written.

Ranking rule (accuracy first, cost second):

1. a case where the method gives no answer (NaN: overflow, underflow,
   degenerate) although the exact problem has one counts as a total loss
   (all the precision's bits), and bits lost are capped there (an error of
   S or more is a total loss however large);
2. methods are ranked by p99 bits lost;
3. methods within ``NOISE_BITS`` of the best p99 are tied on bits lost; among
   them the p99 stability ratio ρ decides (in whole bits), then the worst
   case, then cost (ns per solve, when given, and only beyond a factor 1.5) —
   and the advice says it was a tie. Where the problem's conditioning costs
   every method the same bits, ρ is what tells the evaluations apart.

Confidence is reported as the number of cases behind each figure and the
margin (in bits) to the runner-up.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa

from roundoff.status import Status

#: p99 differences below this many bits are within noise.
NOISE_BITS = 0.5

#: Bits of each data precision (a lost answer loses all of them).
PRECISION_BITS = {"float32": 24.0, "float64": 53.0, "mixed": 24.0}

#: Families grouped into the regimes a user recognises.
REGIMES: dict[str, tuple[str, ...]] = {
    "generic": ("generic", "far", "large", "uwb", "aeronautical", "paper_fig4a"),
    "near the base plane": ("near_plane", "paper_fig4b"),
    "near-collinear stations": ("needle", "cap"),
    "both singularities": ("both",),
    "foot point near a station line": ("foot_near_edge",),
}


@dataclass(frozen=True)
class Score:
    """One method's accuracy (and cost) on a set of cases."""

    method: str
    cases: int
    p99_bits: float
    max_bits: float
    p99_rho: float
    no_answer: float  # share of cases without an answer where the truth has one
    ns_per_solve: float | None


@dataclass(frozen=True)
class Advice:
    """The ranking for one (precision, regime) and what it says."""

    precision: str
    regime: str
    ranking: list[Score]
    tie: bool
    margin_bits: float

    @property
    def best(self) -> str:
        return self.ranking[0].method

    def sentence(self) -> str:
        """The advice in words, with its confidence."""
        if not self.ranking:
            return "no data"
        b = self.ranking[0]
        if len(self.ranking) == 1:
            return f"{b.method} (only method measured; {b.cases} cases)"
        r = self.ranking[1]
        if self.tie:
            return (
                f"{b.method}, tied with {r.method} on bits lost (p99 {b.p99_bits:.1f} vs "
                f"{r.p99_bits:.1f}, within the {NOISE_BITS}-bit noise margin), first on the "
                f"tie-break (p99 ρ {b.p99_rho:.3g} vs {r.p99_rho:.3g}, worst {b.max_bits:.1f} vs "
                f"{r.max_bits:.1f} bits); {b.cases} cases"
            )
        return (
            f"{b.method}: p99 {b.p99_bits:.1f} bits lost (worst {b.max_bits:.1f}), "
            f"{self.margin_bits:.1f} bits better than {r.method} at p99; {b.cases} cases"
        )


def _cols(table: pa.Table | dict[str, npt.NDArray[Any]]) -> dict[str, npt.NDArray[Any]]:
    if isinstance(table, dict):
        return table
    return {n: table.column(n).to_numpy(zero_copy_only=False) for n in table.column_names}


def _score(
    cols: Mapping[str, npt.NDArray[Any]],
    sel: npt.NDArray[np.bool_],
    method: str,
    precision: str,
    costs: Mapping[str, float] | None,
) -> Score:
    bits = cols["bits_lost"][sel].astype(np.float64)
    truth_answered = (
        cols["truth_status"][sel] & int(Status.DEGENERATE_STATIONS | Status.INVALID_INPUT)
    ) == 0
    lost = ~np.isfinite(bits) & truth_answered
    total = PRECISION_BITS.get(precision, 53.0)
    # An error of S or more is a total loss, however many bits beyond it.
    bits = np.minimum(np.where(lost, total, bits), total)
    bits = bits[np.isfinite(bits)]
    rho = cols["rho"][sel].astype(np.float64)
    rho = np.where(lost, np.inf, rho)
    rho = rho[~np.isnan(rho)]
    return Score(
        method,
        int(sel.sum()),
        float(np.quantile(bits, 0.99)) if bits.size else float("nan"),
        float(bits.max()) if bits.size else float("nan"),
        float(np.quantile(rho, 0.99)) if rho.size else float("nan"),
        float(lost.mean()) if lost.size else 0.0,
        None if costs is None else costs.get(method),
    )


def rank(scores: Sequence[Score]) -> tuple[list[Score], bool, float]:
    """Ranked scores, whether the first place is a tie on p99 bits lost, and the margin.

    Methods within ``NOISE_BITS`` of the best p99 bits lost form the leading
    group; inside it the p99 stability ratio decides (in whole bits, so that ρ
    noise does not), then the worst case, then cost. This separates the
    evaluation's fault from the problem's where every method loses the same
    bits to conditioning.
    """
    ordered = sorted(scores, key=lambda s: (s.p99_bits, s.max_bits))
    if len(ordered) < 2:
        return ordered, False, float("inf")
    best = ordered[0].p99_bits
    lead = [s for s in ordered if s.p99_bits - best < NOISE_BITS]
    rest = [s for s in ordered if s.p99_bits - best >= NOISE_BITS]

    def accuracy(s: Score) -> tuple[float, float]:
        rho_bits = float(np.floor(np.log2(max(s.p99_rho, 1.0)))) if np.isfinite(s.p99_rho) else 1e9
        return (rho_bits, float(np.round(s.max_bits)))

    lead.sort(key=accuracy)
    # Among the methods equal on accuracy, cost decides only beyond a factor 1.5
    # (timing noise must not reorder them); otherwise registration order stays.
    top = [x for x in lead if accuracy(x) == accuracy(lead[0])]
    costs = [x.ns_per_solve for x in top if x.ns_per_solve]
    if costs:
        cheapest = min(costs)
        top.sort(
            key=lambda x: (
                0 if not x.ns_per_solve or x.ns_per_solve <= 1.5 * cheapest else x.ns_per_solve
            )
        )
    lead = top + [x for x in lead if x not in top]
    ordered = lead + rest
    return ordered, len(lead) > 1, ordered[1].p99_bits - ordered[0].p99_bits


def advise(
    table: pa.Table | dict[str, npt.NDArray[Any]],
    costs: Mapping[str, float] | None = None,
    regimes: Mapping[str, Sequence[str]] | None = None,
) -> list[Advice]:
    """Advice per (precision, regime) present in the table, then per precision overall.

    ``costs``: ns per solve by method (one dtype), used only to break ties.
    ``regimes``: family groups (default :data:`REGIMES`; families not listed
    form their own regime).
    """
    cols = _cols(table)
    groups = dict(REGIMES if regimes is None else regimes)
    fams = list(dict.fromkeys(cols["family"].tolist()))
    listed = {f for fs in groups.values() for f in fs}
    for f in fams:
        if f not in listed:
            groups[f] = (f,)
    out: list[Advice] = []
    for precision in dict.fromkeys(cols["precision"].tolist()):
        psel = cols["precision"] == precision
        methods = list(dict.fromkeys(cols["method"][psel].tolist()))
        per_regime: list[list[Score]] = []
        for regime, members in groups.items():
            rsel = psel & np.isin(cols["family"], list(members))
            if not rsel.any():
                continue
            scores = [
                _score(cols, rsel & (cols["method"] == m), m, precision, costs) for m in methods
            ]
            per_regime.append(scores)
            ranking, tie, margin = rank(scores)
            out.append(Advice(precision, regime, ranking, tie, margin))
        if len(per_regime) > 1:
            # Overall: the method whose worst regime is best (minimax over regimes).
            overall = []
            for i, m in enumerate(methods):
                rs = [scores[i] for scores in per_regime]
                overall.append(
                    Score(
                        m,
                        sum(r.cases for r in rs),
                        max(r.p99_bits for r in rs),
                        max(r.max_bits for r in rs),
                        max(r.p99_rho for r in rs),
                        max(r.no_answer for r in rs),
                        rs[0].ns_per_solve,
                    )
                )
            ranking, tie, margin = rank(overall)
            out.append(Advice(precision, "overall (worst regime)", ranking, tie, margin))
    return out


def advice_table(advice: Sequence[Advice]) -> str:
    """Markdown: one row per (precision, regime): the recommendation and its evidence."""
    lines = [
        "| precision | regime | use | p99 bits lost | worst | p99 ρ | runner-up | margin (bits) "
        "| cases | tie? |",
        "|---|---|---|---:|---:|---:|---|---:|---:|---|",
    ]
    for a in advice:
        b = a.ranking[0]
        r = a.ranking[1].method if len(a.ranking) > 1 else "—"
        lines.append(
            f"| {a.precision} | {a.regime} | **{b.method}** | {b.p99_bits:.1f} | {b.max_bits:.1f} "
            f"| {b.p99_rho:.3g} | {r} | {a.margin_bits:.1f} | {b.cases} "
            f"| {'yes' if a.tie else 'no'} |"
        )
    return "\n".join(lines)
