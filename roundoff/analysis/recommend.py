"""Which evaluation to use, derived from a results table — never hand-written.

The rule, stated once (and printed with the advice):

1. Every row is scored in bits lost of the data precision P (24 or 53), by the
   failure rule of :class:`roundoff.metrics.Judgement`: an answered case by its
   measured bits (capped at P), a case without an answer where the exact problem
   has one by P (a total loss), a case whose exact problem has no real solution by
   its status: 0 when it is right or the problem lies within rounding of the
   boundary (``in_band``), P when it is wrong.
2. Per method: the p99 of those bits over the regime's cases.
3. **Most accurate**: every method within :data:`NOISE_BITS` of the best p99 — a
   tie is reported as a tie ("any of A, B"), listed by cost, then name.
4. **Cost** is deterministic: floating-point operations per solve
   (:mod:`roundoff.metrics.cost`), never a timing taken during the run. **Use** (the
   cost-aware choice): the cheapest method within :data:`WITHIN_BITS` of the best
   p99; methods of equal cost are a tie.
5. The **Pareto front** of p99 bits lost against cost: the methods no other
   method beats on both.
6. **Overall**: per precision, the same over each method's worst regime.

Nothing here depends on timings or on registration order, so two runs on the
same table give the same advice.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pyarrow as pa

from roundoff.analysis.table import Cols, columns, distinct, equal, first_seen, quantile
from roundoff.core.dtypes import PRECISION_BITS

#: p99 differences below this many bits are ties.
NOISE_BITS = 0.5
#: The cost-aware choice may lose this many bits at p99 against the most accurate.
WITHIN_BITS = 1.0


@dataclass(frozen=True)
class Score:
    """One method's accuracy and cost on a set of cases."""

    method: str
    cases: int
    p99_bits: float
    max_bits: float
    p99_rho: float
    no_answer: float  # share of cases without an answer where the truth has one
    wrong_status: float  # share of status-judged cases flagged wrongly (outside the band)
    ops: float  # floating-point operations per solve (NaN: not counted)
    real_cases: int = 0  # cases whose exact problem has a real solution


@dataclass(frozen=True)
class Advice:
    """The advice for one (precision, regime)."""

    precision: str
    regime: str
    scores: list[Score]  # by p99 bits, then cost, then name

    def _by(self, names: Sequence[str]) -> list[Score]:
        return [s for s in self.scores if s.method in names]

    @property
    def answering(self) -> list[Score]:
        """Methods with at least one answered case (not everything lost)."""
        return [s for s in self.scores if np.isfinite(s.p99_bits)]

    @property
    def best_bits(self) -> float:
        return min((s.p99_bits for s in self.answering), default=float("nan"))

    @property
    def most_accurate(self) -> list[str]:
        """Every method within NOISE_BITS of the best p99 (a tie is a list)."""
        return [s.method for s in self.answering if s.p99_bits - self.best_bits < NOISE_BITS]

    @property
    def use(self) -> list[str]:
        """The cheapest method(s) within WITHIN_BITS of the best p99 (equal cost: a tie)."""
        near = [
            s
            for s in self.answering
            if s.p99_bits - self.best_bits <= WITHIN_BITS and np.isfinite(s.ops)
        ]
        if not near:
            return self.most_accurate
        cheapest = min(s.ops for s in near)
        return [s.method for s in near if s.ops == cheapest]

    @property
    def pareto(self) -> list[str]:
        """Methods not beaten on both p99 bits and cost by another (cost order)."""
        pts = [s for s in self.answering if np.isfinite(s.ops)]
        front = [
            s
            for s in pts
            if not any(
                (o.p99_bits <= s.p99_bits and o.ops <= s.ops)
                and (o.p99_bits < s.p99_bits or o.ops < s.ops)
                for o in pts
            )
        ]
        return [s.method for s in sorted(front, key=lambda s: (s.ops, s.method))]

    @property
    def no_solution(self) -> bool:
        """No case of the regime has a real solution (every case judged by status)."""
        return all(s.real_cases == 0 for s in self.scores)

    @property
    def nobody_answers(self) -> bool:
        """No method can answer here: no case has a real solution, or every method lost
        every case that has one."""
        return (
            not self.answering
            or self.no_solution
            or all(s.no_answer == 1.0 for s in self.answering)
        )

    @property
    def rightly_flagged(self) -> list[str]:
        """Methods whose status is never wrong outside the band (for status-only regimes)."""
        return [s.method for s in self.scores if s.wrong_status == 0.0]

    def score(self, method: str) -> Score:
        """The score of one method in this advice.

        Parameters
        ----------
        method : str

        Returns
        -------
        Score
            KeyError if the method was not scored here.
        """
        return next(s for s in self.scores if s.method == method)

    def sentence(self) -> str:
        """The advice in words, every number from the scores.

        Returns
        -------
        str
            One sentence naming the method to use and why.
        """
        if not self.scores:
            return "no data"
        if not self.answering or (self.nobody_answers and not self.no_solution):
            return "no method answers: every case is a total loss for every method"
        if self.no_solution:
            right = ", ".join(self.rightly_flagged) or "none"
            return (
                "no method answers: no case here has a solution; judged by status alone, "
                f"{right} flag every case rightly; {self.scores[0].cases} cases"
            )
        acc = self.most_accurate
        use = self.use
        head = " or ".join(use) if len(use) > 1 else use[0]
        b = self.score(use[0])
        parts = [
            f"use {head} ({b.p99_bits:.2f} bits lost at p99, {b.ops:.0f} operations per solve)"
            if np.isfinite(b.ops)
            else f"use {head} ({b.p99_bits:.2f} bits lost at p99; cost not counted)"
        ]
        if set(acc) != set(use):
            a = self.score(acc[0])
            tie = "any of " + ", ".join(acc) if len(acc) > 1 else acc[0]
            parts.append(f"most accurate: {tie} ({a.p99_bits:.2f} bits at p99)")
        elif len(acc) > 1:
            parts.append("a tie on accuracy and cost")
        if b.no_answer > 0:
            parts.append(f"{100 * b.no_answer:.1f}% of its cases unanswered")
        return "; ".join(parts) + f"; {b.cases} cases"


def _row_bits(
    cols: Mapping[str, npt.NDArray[np.generic]], sel: npt.NDArray[np.bool_], p: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """Per row of ``sel``: its score in bits (status-judged rows 0 or p), whether it is
    judged by status, and whether its status is right (or within the band)."""
    bits = cols["bits_lost"][sel].astype(np.float64)
    by_status = cols["truth_status"][sel] != 0
    right = (cols["status"][sel] == cols["truth_status"][sel]) | cols["in_band"][sel]
    return np.where(by_status, np.where(right, 0.0, p), bits), by_status, right


def score(
    cols: Mapping[str, npt.NDArray[np.generic]],
    sel: npt.NDArray[np.bool_],
    method: str,
    precision: str,
    ops: float,
) -> Score:
    """The score of one method on a selection of rows of one precision.

    Parameters
    ----------
    cols : mapping of str to ndarray
        The results table's columns.
    sel : ndarray of bool
        The rows (one method, one precision, one regime or all).
    method, precision : str
        What is scored.
    ops : float
        Operations per solve (its cost).

    Returns
    -------
    Score
        p99 and worst bits lost, p99 ρ, the no-answer share, wrong statuses, cost.
    """
    p = PRECISION_BITS.get(precision, 53.0)
    bits, by_status, right = _row_bits(cols, sel, p)
    real = ~by_status
    lost = cols["lost"][sel]
    return Score(
        method,
        int(sel.sum()),
        quantile(bits, 0.99),
        float(np.nanmax(bits)) if np.isfinite(bits).any() else float("nan"),
        quantile(cols["rho"][sel][real], 0.99) if real.any() else float("nan"),
        float(lost[real].mean()) if real.any() else 0.0,
        float((~right[by_status]).mean()) if by_status.any() else 0.0,
        ops,
        int(real.sum()),
    )


def _ordered(scores: list[Score]) -> list[Score]:
    def key(s: Score) -> tuple[float, float, str]:
        bits = s.p99_bits if np.isfinite(s.p99_bits) else np.inf
        return (round(bits, 6), s.ops if np.isfinite(s.ops) else np.inf, s.method)

    return sorted(scores, key=key)


def advise(
    table: pa.Table | Cols,
    ops: Mapping[str, Mapping[str, float]] | None = None,
    regimes: Mapping[str, str] | None = None,
) -> list[Advice]:
    """Advice per (precision, regime) present in the table, then per precision overall.

    Parameters
    ----------
    table : pyarrow.Table or dict of ndarray
        A results table.
    ops : mapping, optional
        Operations per solve by method and dtype
        (:func:`roundoff.metrics.cost.operation_counts`; mixed uses float64's).
    regimes : mapping of str to str, optional
        Family → regime (a family file's ``regime``); families not named form
        their own regime.

    Returns
    -------
    list of Advice
        Most accurate methods (ties within :data:`NOISE_BITS`), the one to use
        (cheapest within :data:`WITHIN_BITS`), the Pareto set and the sentence.
    """
    cols = columns(table)
    # Integer codes: comparing millions of strings per (regime, method) dominated otherwise.
    names, family_code = distinct(cols["family"])
    regime_names, regime_of_family = np.unique(
        np.array([(regimes or {}).get(str(f), str(f)) for f in names], dtype=str),
        return_inverse=True,
    )
    regime_code = regime_of_family.ravel()[family_code]
    method_names, method_code = distinct(cols["method"])
    out: list[Advice] = []
    for precision in first_seen(cols["precision"]):
        psel = equal(cols["precision"], precision)
        present = np.zeros(method_names.size, dtype=bool)
        present[method_code[psel]] = True
        methods = sorted(str(m) for m in method_names[present])
        dtype = "float32" if precision == "float32" else "float64"
        per_regime: list[Advice] = []
        for r in _first_codes(regime_code, psel):
            rsel = psel & (regime_code == r)
            scores = [
                score(
                    cols,
                    rsel & (method_code == np.searchsorted(method_names, m)),
                    m,
                    precision,
                    float((ops or {}).get(m, {}).get(dtype, np.nan)),
                )
                for m in methods
            ]
            per_regime.append(Advice(precision, str(regime_names[r]), _ordered(scores)))
        out += per_regime
        if len(per_regime) > 1:
            overall = []
            for m in methods:
                rs = [a.score(m) for a in per_regime]
                answered = [r for r in rs if np.isfinite(r.p99_bits)]
                overall.append(
                    Score(
                        m,
                        sum(r.cases for r in rs),
                        max((r.p99_bits for r in answered), default=float("nan")),
                        max((r.max_bits for r in answered), default=float("nan")),
                        max((r.p99_rho for r in rs if np.isfinite(r.p99_rho)), default=np.nan),
                        max(r.no_answer for r in rs),
                        max(r.wrong_status for r in rs),
                        rs[0].ops,
                        sum(r.real_cases for r in rs),
                    )
                )
            out.append(Advice(precision, "overall (worst regime)", _ordered(overall)))
    return out


def _first_codes(codes: npt.NDArray[np.int64], sel: npt.NDArray[np.bool_]) -> list[int]:
    """The codes present in the rows ``sel``, in order of first appearance."""
    picked = codes[sel]
    _, first = np.unique(picked, return_index=True)
    return [int(picked[i]) for i in np.sort(first)]


def mixed_advice(advice: Sequence[Advice]) -> str | None:
    """Float32 data on float64 hardware: the mixed scheme's advice against pure float32's.

    Parameters
    ----------
    advice : sequence of Advice
        As :func:`advise` returns it.

    Returns
    -------
    str or None
        One sentence; None if the table has no mixed rows.
    """
    by = {(a.precision, a.regime): a for a in advice}
    key = "overall (worst regime)"
    mixed, f32 = by.get(("mixed", key)), by.get(("float32", key))
    if mixed is None or not mixed.answering:
        return None
    m = mixed.score(mixed.use[0])
    text = (
        f"Float32 data on float64 hardware (mixed): use {' or '.join(mixed.use)} — "
        f"{m.p99_bits:.2f} float32 bits lost at p99 in its worst regime, "
        f"{m.ops:.0f} float64 operations per solve"
    )
    if f32 is not None and f32.answering:
        s = f32.score(f32.use[0])
        text += (
            f"; in float32 throughout the choice would be {' or '.join(f32.use)} "
            f"({s.p99_bits:.2f} bits at p99, {s.ops:.0f} float32 operations)"
        )
    return text + "."
