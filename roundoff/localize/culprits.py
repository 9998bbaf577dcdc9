"""Where the bits go: the report's reading of a localized sweep (pure; no I/O).

A localized results table (:data:`roundoff.harness.LOCALIZED_SCHEMA`) holds,
per case × evaluation × precision, the bits lost by each named intermediate
and the final error with that one intermediate exact. This module turns it
into a verdict per family × evaluation: which intermediate dominates the loss
and how many bits fixing it alone recovers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.analysis.table import Cols, groups
from roundoff.core import portable
from roundoff.core.dtypes import unit_roundoff

#: A case "loses" when it loses at least this many bits; only those are localized
#: (below it, the shares are ratios of rounding noise).
LOSS_BITS = 4.0
#: Intermediates a verdict can name, Cayley–Menger quantities first: within
#: :data:`TIE_BITS` of each other the cause (D4) is named before its symptom (height),
#: and one of B1, B2 before the pair (B1+B2: identity (8)'s two square roots).
QUANTITIES = ("D3", "D4", "B1", "B2", "B1+B2")
SINGLE = (*QUANTITIES, "foot", "height", "normal")
TIE_BITS = 0.5
#: A culprit must recover at least this fraction of the median bits lost.
EXPLAINS = 0.5
#: Above this median ρ (over the losing cases) the evaluation, not the problem, is at fault.
RHO_FAULT = 10.0


@dataclass(frozen=True)
class Culprit:
    """The localization of one family × precision × evaluation, over its losing cases.

    Each losing case has its own culprit: the intermediate whose fixing recovers
    the most bits (a Cayley–Menger quantity first within :data:`TIE_BITS`).
    """

    family: str
    precision: str
    method: str
    cases: int  # cases losing at least LOSS_BITS
    total: int
    median_bits: float  # median bits lost over those cases
    median_rho: float  # median ρ over those cases, in units of the compute dtype
    names: tuple[tuple[str, float], ...]  # per-case culprits: (name, fraction), most frequent first
    recovered: float  # median over the cases of the bits its own culprit's fixing recovers
    share: float  # median share of the error that fixing it removes, 1 - e_u(fixed) / e_u
    cm_recovered: float  # median bits recovered with D3, D4, B1, B2 all exact (NaN: n/a)
    diagnosis: str

    @property
    def name(self) -> str:
        """The most frequent culprit, with the next ones as frequent as a fifth of the cases."""
        return _frequent(self.names)

    @property
    def explained(self) -> bool:
        """Whether fixing one intermediate recovers most of the loss."""
        return self.recovered >= EXPLAINS * self.median_bits

    def culprit_text(self) -> str:
        """The culprits with their frequencies.

        Returns
        -------
        str
            E.g. "B2 (52%) / B1 (47%)".
        """
        return " / ".join(f"{n} ({f:.0%})" for n, f in self.names if f >= 0.2) or self.name

    def brief(self) -> str:
        """One line for the claims' tables.

        Returns
        -------
        str
        """
        several = sum(f >= 0.2 for _, f in self.names) > 1
        fix = "fixing each case's culprit alone" if several else "fixing it alone"
        head = (
            f"{self.culprit_text()}: {fix} recovers {self.recovered:.1f} of "
            f"{self.median_bits:.1f} bits (median)"
        )
        if np.isfinite(self.cm_recovered) and not set(self.name.split(" / ")) <= set(QUANTITIES):
            head += f"; D3, D4, B1, B2 all exact: {self.cm_recovered:.1f}"
        if self.explained:
            return head
        return f"{self.diagnosis} — best: {head}"


def _frequent(names: Sequence[tuple[str, float]]) -> str:
    """The culprits of at least a fifth of the cases (the most frequent one if none is)."""
    return " / ".join(n for n, f in names if f >= 0.2) or names[0][0]


def _recovered(e_u: npt.NDArray[Any], fixed: npt.NDArray[Any]) -> npt.NDArray[np.float64]:
    with np.errstate(all="ignore"):
        return portable.log2(np.fmax(e_u, 1.0)) - portable.log2(
            np.fmax(fixed.astype(np.float64), 1.0)
        )


def _median(x: npt.NDArray[Any]) -> float:
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else float("nan")


def localized(cols: Mapping[str, npt.NDArray[Any]]) -> bool:
    """Whether a table carries the localization columns.

    Parameters
    ----------
    cols : mapping of str to ndarray

    Returns
    -------
    bool
    """
    return "fixed_foot" in cols


def case_culprits(
    cols: Mapping[str, npt.NDArray[Any]], rows: npt.NDArray[np.intp]
) -> tuple[list[str], npt.NDArray[np.intp], npt.NDArray[np.float64]]:
    """Per row: its culprit intermediate and the bits its fixing recovers.

    Parameters
    ----------
    cols : mapping of str to ndarray
        A localized results table.
    rows : ndarray of intp

    Returns
    -------
    names : list of str
        The intermediates of :data:`SINGLE` the rows have.
    culprit : ndarray of intp
        Per row, an index into ``names``.
    recovered : ndarray of float64
        Per row, the bits fixing it recovers.
    """
    e_u = cols["e_u"][rows]
    names = [k for k in SINGLE if np.isfinite(cols[f"fixed_{k}"][rows]).any()]
    R = np.stack([_recovered(e_u, cols[f"fixed_{k}"][rows]) for k in names], axis=1)
    R = np.where(np.isfinite(R), R, -np.inf)
    best = R.max(axis=1)
    # The first name (Cayley–Menger quantities come first) within TIE_BITS of the best.
    pick = np.argmax(R >= (best - TIE_BITS)[:, None], axis=1)
    return names, pick, R[np.arange(rows.size), pick]


def culprits(cols: Cols, min_cases: int = 20, min_fraction: float = 0.01) -> list[Culprit]:
    """One :class:`Culprit` per family × precision × evaluation with enough losing cases.

    Parameters
    ----------
    cols : dict of str to ndarray
        A localized results table.
    min_cases : int
    min_fraction : float
        A group needs at least this many losing cases and this share of its rows.

    Returns
    -------
    list of Culprit
    """
    out = []
    for (family, precision, method), idx in groups(cols, ["family", "precision", "method"]):
        bits = cols["bits_lost"][idx]
        # Only answered cases have an error to localize (a lost one has no answer at all).
        answered = np.isfinite(cols["e_u"][idx].astype(np.float64))
        lose = idx[answered & np.isfinite(bits) & (bits >= LOSS_BITS)]
        if lose.size < max(min_cases, min_fraction * idx.size):
            continue
        e_u = cols["e_u"][lose]
        med_bits = _median(cols["bits_lost"][lose])
        names, pick, rec = case_culprits(cols, lose)
        counts = np.bincount(pick, minlength=len(names)) / lose.size
        order = np.argsort(-counts, kind="stable")
        freq = tuple((names[i], float(counts[i])) for i in order if counts[i] > 0)
        fixed = np.stack([cols[f"fixed_{k}"][lose] for k in names], axis=1)
        with np.errstate(all="ignore"):
            share = _median(1 - fixed[np.arange(lose.size), pick].astype(np.float64) / e_u)
        recovered = _median(rec)
        cm_f = cols["fixed_CM"][lose]
        cm = _median(_recovered(e_u, cm_f)) if np.isfinite(cm_f).any() else float("nan")
        # ρ in units of the compute dtype: a mixed evaluation is backward stable when its
        # error is of order u(float64) κ S, far below the u(float32) its e_u is counted in.
        ratio = unit_roundoff(str(cols["dtype"][lose[0]])) / unit_roundoff(
            str(cols["compute_dtype"][lose[0]])
        )
        rho = _median(cols["rho"][lose] * ratio)
        if recovered >= EXPLAINS * med_bits:
            diagnosis = _frequent(freq)
        elif np.isfinite(cm) and cm >= EXPLAINS * med_bits:
            diagnosis = "D3, D4, B1, B2 together (correlated errors; no single one)"
        elif np.isfinite(rho) and rho <= RHO_FAULT:
            diagnosis = (
                "none: spread over foot, height, normal at median ρ ≤ "
                f"{RHO_FAULT:g} (the problem's conditioning)"
            )
        elif np.isfinite(cm):
            diagnosis = (
                f"formula (12) itself (with D3, D4, B1, B2 correctly rounded it still "
                f"loses {med_bits - cm:.1f} bits)"
            )
        else:
            diagnosis = "spread over foot, height, normal"
        out.append(
            Culprit(
                str(family),
                str(precision),
                str(method),
                int(lose.size),
                int(idx.size),
                med_bits,
                rho,
                freq,
                recovered,
                share,
                cm,
                diagnosis,
            )
        )
    return out


def find(found: Sequence[Culprit], family: str, precision: str, method: str) -> Culprit | None:
    """The culprit of one group, if it was localized.

    Parameters
    ----------
    found : sequence of Culprit
    family, precision, method : str

    Returns
    -------
    Culprit or None
    """
    for c in found:
        if (c.family, c.precision, c.method) == (family, precision, method):
            return c
    return None
