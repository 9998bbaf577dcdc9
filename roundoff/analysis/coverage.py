"""What the multi-station truth covers: where it answers, and where the data can tell
the side of the stations' plane (pure: columns in, counts out)."""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.analysis.table import Cols, groups
from roundoff.core.status import NO_ANSWER, Status


def truth_coverage(cols: Cols) -> list[dict[str, Any]]:
    """How the exact truth answered each family's cases, per data dtype and objective.

    Parameters
    ----------
    cols : dict of ndarray
        The multi-station table's columns (``truth_status`` per row).

    Returns
    -------
    list of dict
        Keys family, data ("float32": the float32 and mixed rows; "float64"),
        objective, cases (distinct), answered, not_converged (no certified minimizer
        found), no_unique (DEGENERATE_STATIONS: no unique minimizer — collinear
        stations, and for the linearized systems coplanar ones), other (any other
        no-answer flag). ``best_triple``'s per-triple references are left out.
    """
    data = np.where(cols["precision"] == "float64", "float64", "float32")
    keep = cols["objective"] != "triple"
    table = {k: np.asarray(v)[keep] for k, v in cols.items()}
    table["data"] = data[keep]
    out = []
    for (fam, dt, obj), idx in groups(table, ["family", "data", "objective"]):
        _, first = np.unique(table["case"][idx], return_index=True)
        ts = table["truth_status"][idx[first]].astype(np.int64)
        none = (ts & (int(NO_ANSWER) | int(Status.NOT_CONVERGED))) != 0
        nc = (ts & int(Status.NOT_CONVERGED)) != 0
        col = (ts & int(Status.DEGENERATE_STATIONS)) != 0
        out.append(
            {
                "family": str(fam),
                "data": str(dt),
                "objective": str(obj),
                "cases": int(ts.size),
                "answered": int((~none).sum()),
                "not_converged": int(nc.sum()),
                "no_unique": int((col & ~nc).sum()),
                "other": int((none & ~nc & ~col).sum()),
            }
        )
    return out


def side_shares(amb: np.ndarray, ok: np.ndarray) -> dict[str, float]:
    """The side flag's misses and false alarms.

    Parameters
    ----------
    amb : ndarray of bool
        The truth's AMBIGUOUS_SIDE per row.
    ok : ndarray of bool
        The solver's side flag is the truth's (``side_ok``).

    Returns
    -------
    dict
        side_missed (share of the ambiguous rows not flagged), side_false (share of the
        others flagged).
    """
    return {
        "side_missed": float(np.mean(~ok[amb])) if amb.any() else 0.0,
        "side_false": float(np.mean(~ok[~amb])) if (~amb).any() else 0.0,
    }


def identifiable(cols: Cols) -> np.ndarray:
    """Rows whose side the data can tell: neither the truth's AMBIGUOUS_SIDE (at the
    family's σ) nor exactly coplanar stations.

    Parameters
    ----------
    cols : dict of ndarray

    Returns
    -------
    ndarray of bool
    """
    n = len(cols["method"])
    amb = np.asarray(cols.get("ambiguous", np.zeros(n, dtype=bool)), dtype=bool)
    ts = np.asarray(cols.get("truth_status", np.zeros(n, dtype=np.int64)), dtype=np.int64)
    return ~amb & ((ts & int(Status.COPLANAR_STATIONS)) == 0)
