"""Reading the multi-station results: accuracy per family, efficiency per noise level,
and the recommendation for n ≥ 4 stations (pure: arrays in, numbers and advice out).

The rule, stated before any result is read (the judging itself is
:mod:`roundoff.metrics.multistation`):

1. **Sound** in a family: p99 bits lost (total losses count as all the bits) at most
   max(half the precision's bits, the best p99 any least-squares solver reaches in
   that family + 2), and always below all the bits (losing everything is never
   sound, even where every solver does). A minimizer can be ill-conditioned (nearly
   collinear stations); then the question is whether a solver computes its answer
   as well as the best one does. ``best_triple`` is judged by the same bound but
   sets none (its reference is a three-station problem). A solver is sound if it
   is sound in every family.
2. **Efficient**: RMSE / CRB (the Cramér–Rao bound, RMS over the cases) at most
   1.10 × the smallest RMSE / CRB any solver reaches at the same n, noise level and
   precision, at every noise level 0 < σ_r ≤ 1% of the array in the noise-sweep
   family and every n measured, answering at least 99% of the cases there (an RMSE
   over the survivors is no reference and no proof; nor is one of a solver measured
   on a subsample of the cases). With few stations and large noise even maximum
   likelihood stays above the bound, which holds asymptotically: the best measured
   is the reference.
3. Among the solvers that are both, the recommendation is the one of the lowest cost
   class (closed form < iterative < one case at a time in Python: the registry's
   ``cost_class``, never a timing), then the fewest worst-family p99 bits lost, then
   the smallest worst RMSE/CRB; equal on all three is a tie, reported as such. If
   none is both, the one named comes closest in this order: efficient, then sound,
   then the smallest largest share of total losses in any family, then the fewest
   worst-family p99 bits lost; the advice says that no solver met the rule and what
   the named one missed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from roundoff.analysis.coverage import identifiable, side_shares
from roundoff.analysis.coverage import truth_coverage as truth_coverage  # the report's name
from roundoff.analysis.table import Cols, groups, quantile
from roundoff.core.dtypes import PRECISION_BITS
from roundoff.multi import get_multi_method

#: The family whose noise sweep decides efficiency, and the noise levels that count.
NOISE_FAMILY = "m_noise"
MAX_NOISE = 0.01
EFFICIENT = 1.10
#: The least share of a family's answered cases on which a sound solver's side flag
#: must be the truth's (rule 1).
SIDE_AGREE = 0.99


def accuracy(cols: Cols) -> list[dict[str, Any]]:
    """Per family × precision × method: cases, p99 e_u and bits lost, losses.

    Parameters
    ----------
    cols : dict of ndarray
        The multi-station table's columns.

    Returns
    -------
    list of dict
        Keys family, precision, method, objective, cases (where the truth answers),
        p99_eu, p99_bits, lost (share of total losses), status_wrong (share of the
        truth's no-answer cases the solver answered anyway), other_minimum (share that
        ended at a certified local minimum other than the truth's global one),
        ambiguous (share whose side the data cannot tell: the truth's AMBIGUOUS_SIDE),
        side_wrong (share where the solver's side flag is not the truth's),
        side_missed (share of the ambiguous ones it did not flag), side_false (share
        of the others it flagged).
    """
    out = []
    # Tables written before the columns existed: nothing marked.
    other = cols.get("other_minimum", np.zeros(len(cols["method"]), dtype=bool))
    amb = cols.get("ambiguous", np.zeros(len(cols["method"]), dtype=bool))
    side_ok = cols.get("side_ok", np.ones(len(cols["method"]), dtype=bool))
    for (fam, prec, meth), idx in groups(cols, ["family", "precision", "method"]):
        truth_answers = np.isfinite(cols["e_u"][idx]) | np.isinf(cols["e_u"][idx])
        sel = idx[truth_answers]
        none = idx[~truth_answers]
        out.append(
            {
                "family": str(fam),
                "precision": str(prec),
                "method": str(meth),
                "objective": str(cols["objective"][idx[0]]),
                "cases": int(sel.size),
                "p99_eu": quantile(cols["e_u"][sel], 0.99) if sel.size else float("nan"),
                "p99_bits": quantile(cols["bits_lost"][sel], 0.99) if sel.size else float("nan"),
                "lost": float(np.mean(~cols["answered"][sel])) if sel.size else 0.0,
                "status_wrong": float(np.mean(~cols["status_ok"][none])) if none.size else 0.0,
                "other_minimum": float(np.mean(other[sel])) if sel.size else 0.0,
                "ambiguous": float(np.mean(amb[sel])) if sel.size else 0.0,
                "side_wrong": float(np.mean(~side_ok[sel])) if sel.size else 0.0,
                **side_shares(amb[sel], side_ok[sel]),
            }
        )
    return out


def efficiency(cols: Cols, family: str | None = NOISE_FAMILY) -> list[dict[str, Any]]:
    """RMSE against the true point over the RMS Cramér–Rao bound, per noise level.

    Parameters
    ----------
    cols : dict of ndarray
    family : str or None
        The noise-sweep family (None: every row).

    Returns
    -------
    list of dict
        Keys n, noise (σ_r / array size), precision, method, rmse, crb, ratio,
        answered (share of cases with an answer), over the cases whose side is
        identifiable (:func:`identifiable`); ambiguous (the share left out).
    """
    sel = cols["family"] == family if family is not None else None
    side = identifiable(cols)
    out = []
    for (n, value, prec, meth), every in groups(cols, ["n", "value", "precision", "method"], sel):
        idx = every[side[every]]
        if not idx.size:
            continue
        err = cols["err_true"][idx]
        ok = np.isfinite(err)
        bound = cols["crb"][idx]
        rmse = float(np.sqrt(np.mean(err[ok] ** 2))) if ok.any() else float("nan")
        crb_rms = float(np.sqrt(np.mean(bound[np.isfinite(bound)] ** 2)))
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = rmse / crb_rms if crb_rms > 0 else float("nan")
        out.append(
            {
                "n": int(n),
                "noise": float(value),
                "precision": str(prec),
                "method": str(meth),
                "rmse": rmse,
                "crb": crb_rms,
                "ratio": float(ratio),
                "answered": float(ok.mean()),
                "ambiguous": 1.0 - idx.size / every.size,
            }
        )
    return out


@dataclass(frozen=True)
class MultiScore:
    """One solver's standing under the rule (module docstring)."""

    method: str
    worst_p99_bits: float
    worst_family: str
    worst_ratio: float
    sound: bool
    efficient: bool
    cost_class: int
    #: The largest share of total losses in any family, and that family.
    worst_lost: float = 0.0
    lost_family: str = ""
    #: The largest share of wrong side flags in any family, and that family.
    worst_side: float = 0.0
    side_family: str = ""
    #: Why it is not efficient: the cell furthest beyond its limit ("" when efficient).
    inefficient: str = ""
    #: The cases behind the worst p99.
    worst_cases: int = 0

    def key(self) -> tuple[Any, ...]:
        """The ranking key, smaller first (rule 3 of the module docstring).

        Returns
        -------
        tuple
        """
        if self.sound and self.efficient:
            return (0, self.cost_class, self.worst_p99_bits, self.worst_ratio)
        return (
            1,
            not self.efficient,
            not self.sound,
            round(self.worst_lost, 3),
            self.worst_p99_bits,
            self.worst_ratio,
        )


@dataclass(frozen=True)
class MultiAdvice:
    """The ranking of one precision and its one-sentence advice."""

    precision: str
    scores: list[MultiScore]
    tied: list[str]

    def sentence(self) -> str:
        """The advice in words, with the numbers that decided it.

        Returns
        -------
        str
        """
        if not self.scores:
            return f"{self.precision}: nothing measured."
        best = self.scores[0]
        who = " and ".join(self.tied) if len(self.tied) > 1 else best.method
        tie = " (a tie: equal on every criterion)" if len(self.tied) > 1 else ""
        if best.sound and best.efficient and not np.isfinite(best.worst_ratio):
            return (
                f"{self.precision}: use {who}{tie} — sound in every family (worst p99 "
                f"{best.worst_p99_bits:.1f} bits lost, in {best.worst_family}); efficiency "
                "not judged: no noisy cases."
            )
        if best.sound and best.efficient:
            return (
                f"{self.precision}: use {who}{tie} — sound in every family (worst p99 "
                f"{best.worst_p99_bits:.1f} bits lost, in {best.worst_family}) and within "
                f"{EFFICIENT:.2f}× the most efficient solver's RMSE/CRB at every noise level "
                f"up to {100 * MAX_NOISE:.0f}% (its worst RMSE/CRB {best.worst_ratio:.2f})."
            )
        why = []
        why.append("efficient" if best.efficient else f"not efficient ({best.inefficient})")
        if not best.sound:
            lost = (
                f", {100 * best.worst_lost:.0f}% of its cases lost in {best.lost_family}"
                if best.worst_lost > 0
                else ""
            )
            side = (
                f", side flag wrong in {100 * best.worst_side:.1f}% of {best.side_family}"
                if best.worst_side > 1 - SIDE_AGREE
                else ""
            )
            why.append(
                f"not sound (p99 {best.worst_p99_bits:.1f} bits lost in "
                f"{best.worst_family}{lost}{side})"
            )
        return (
            f"{self.precision}: no solver met the rule; {who}{tie} comes closest: "
            + " but ".join(why)
            + "."
        )


def advise(
    cols: Cols, precisions: Sequence[str] | None = None, noise_family: str | None = NOISE_FAMILY
) -> list[MultiAdvice]:
    """Rank the solvers per precision by the rule of the module docstring.

    Parameters
    ----------
    cols : dict of ndarray
        The multi-station table's columns.
    precisions : sequence of str, optional
        Default every precision in the table.
    noise_family : str or None
        The family whose noise levels decide efficiency (None: every row, as for a
        user's own region).

    Returns
    -------
    list of MultiAdvice
    """
    acc = accuracy(cols)
    eff = [e for e in efficiency(cols, noise_family) if 0 < e["noise"] <= MAX_NOISE]
    precs = list(precisions or dict.fromkeys(cols["precision"].tolist()))
    out = []
    for prec in precs:
        rows = [a for a in acc if a["precision"] == prec]
        best, floor = _best_p99(rows), dict[tuple[int, float], float]()
        for e in eff:
            # A solver that leaves cases unanswered has a survivor's RMSE, and one measured
            # on a subsample (per_row) another sample's: neither is the reference.
            if (
                e["precision"] == prec
                and np.isfinite(e["ratio"])
                and e["answered"] >= 0.99
                and not get_multi_method(e["method"]).per_row
            ):
                nk = (e["n"], e["noise"])
                floor[nk] = min(floor.get(nk, np.inf), e["ratio"])
        scores = []
        for meth in dict.fromkeys(a["method"] for a in rows):
            mine = [a for a in rows if a["method"] == meth]
            # Ties go to the family that loses more (then the other measure, then the
            # first name): a tie must not name a family where the solver does well.
            worst = min(mine, key=lambda a: (-a["p99_bits"], -a["lost"], a["family"]))
            most_lost = min(mine, key=lambda a: (-a["lost"], -a["p99_bits"], a["family"]))
            sided = min(mine, key=lambda a: (-a.get("side_wrong", 0.0), a["family"]))
            sound = all(_sound(a, best) for a in mine)
            mine_eff = [e for e in eff if e["precision"] == prec and e["method"] == meth]
            worst_ratio = max((e["ratio"] for e in mine_eff), default=float("inf"))
            # No noisy cases here (a user's noise-free region): rule 2 is not applied.
            judged = any(e["precision"] == prec for e in eff)
            # Rule 2: an RMSE over a subsample (a per_row solver) proves nothing either.
            why = _inefficient(mine_eff, floor, get_multi_method(meth).per_row) if judged else ""
            efficient = not why
            scores.append(
                MultiScore(
                    meth,
                    float(worst["p99_bits"]),
                    worst["family"],
                    float(worst_ratio),
                    bool(sound),
                    efficient,
                    get_multi_method(meth).cost_class,
                    float(most_lost["lost"]),
                    most_lost["family"],
                    float(sided.get("side_wrong", 0.0)),
                    sided["family"],
                    why,
                    int(worst.get("cases", 0)),
                )
            )
        scores.sort(key=lambda s: (s.key(), s.method))
        tied = [s.method for s in scores if scores and s.key() == scores[0].key()]
        out.append(MultiAdvice(prec, scores, tied))
    return out


def _inefficient(mine: list[dict[str, Any]], floor: dict[Any, float], per_row: bool) -> str:
    """Why rule 2 fails for one solver's efficiency cells ("" where it holds): the cell
    furthest beyond its limit (EFFICIENT × the best ratio there), with n, σ_r, its ratio
    and the limit; a cell answered on under 99% of its cases fails first."""
    if per_row:
        return "RMSE over a subsample of the cases"
    if not mine:
        return "no efficiency measured"
    worst, text = 1.0, ""
    for e in sorted(mine, key=lambda e: (e["n"], e["noise"])):
        where = f"n = {e['n']}, σ_r = {100 * e['noise']:g}%"
        limit = EFFICIENT * floor.get((e["n"], e["noise"]), np.inf)
        if e["answered"] < 0.99:
            beyond, why = np.inf, f"{100 * e['answered']:.0f}% answered at {where}"
        elif not np.isfinite(e["ratio"]):
            beyond, why = np.inf, f"RMSE/CRB {e['ratio']} at {where}"
        else:
            beyond = e["ratio"] / limit if limit > 0 else np.inf
            # As many decimals as it takes for the two to read apart.
            d = next((d for d in range(3, 10) if f"{e['ratio']:.{d}f}" != f"{limit:.{d}f}"), 9)
            why = f"RMSE/CRB {e['ratio']:.{d}f} > {limit:.{d}f} at {where}"
        if beyond > worst:
            worst, text = beyond, why
    return text


def sound_bound(precision: str, best_p99_bits: float) -> float:
    """The most p99 bits a sound solver may lose in a family (rule 1).

    Parameters
    ----------
    precision : str
    best_p99_bits : float
        The best least-squares solver's p99 bits lost in that family.

    Returns
    -------
    float
        max(half the bits, best + 2), but always below all the bits: losing
        everything is never sound, even where every solver does.
    """
    bits = PRECISION_BITS[precision]
    return min(max(bits / 2, best_p99_bits + 2), bits - 1)


def sound_where(cols: Cols) -> dict[tuple[str, str], list[str]]:
    """Per family × precision, the solvers sound there (rule 1 of the module docstring).

    Parameters
    ----------
    cols : dict of ndarray
        The multi-station table's columns.

    Returns
    -------
    dict of (family, precision) to list of str
        In the table's method order.
    """
    acc = accuracy(cols)
    best = _best_p99(acc)
    out: dict[tuple[str, str], list[str]] = {}
    for a in acc:
        out.setdefault((a["family"], a["precision"]), [])
        if _sound(a, best):
            out[(a["family"], a["precision"])].append(a["method"])
    return out


def _best_p99(acc: list[dict[str, Any]]) -> dict[tuple[str, str], float]:
    """The best p99 bits lost of any least-squares solver per (family, precision)."""
    best: dict[tuple[str, str], float] = {}
    for a in acc:
        if a["objective"] != "triple":
            key = (a["family"], a["precision"])
            best[key] = min(best.get(key, np.inf), a["p99_bits"])
    return best


def _sound(a: dict[str, Any], best: dict[tuple[str, str], float]) -> bool:
    """Rule 1 for one accuracy row."""
    ref = best.get((a["family"], a["precision"]), np.inf)
    side = a.get("side_wrong", 0.0) <= 1 - SIDE_AGREE
    return bool(a["p99_bits"] <= sound_bound(a["precision"], ref) and side)


def as_columns(table: Any) -> Cols:
    """The multi-station table's columns as numpy arrays (see roundoff.analysis.table).

    Parameters
    ----------
    table : pyarrow.Table or dict of ndarray

    Returns
    -------
    dict of str to ndarray
    """
    from roundoff.analysis.table import columns

    cols = columns(table)
    for key in ("answered", "status_ok", "band", "other_minimum", "ambiguous", "side_ok"):
        if key in cols:
            cols[key] = np.asarray(cols[key], dtype=bool)
    return cols
