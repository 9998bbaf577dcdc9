"""Reading a results table (:data:`roundoff.harness.SCHEMA`): columns, selections,
groups and quantiles — shared by the analyses (recommend, where) and the report.

Pure functions of arrays: no I/O.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa

Cols = dict[str, npt.NDArray[Any]]


def columns(table: pa.Table | Cols) -> Cols:
    """The table's columns as numpy arrays (a dict of columns passes through).

    String columns become fixed-width unicode arrays (through their dictionary),
    so that comparisons and grouping run in C rather than element by element.

    Parameters
    ----------
    table : pyarrow.Table or dict of ndarray

    Returns
    -------
    dict of str to ndarray
    """
    if isinstance(table, dict):
        return table
    out: Cols = {}
    for name in table.column_names:
        col = table.column(name)
        if pa.types.is_string(col.type) or pa.types.is_large_string(col.type):
            enc = col.combine_chunks().dictionary_encode()
            words = np.array(enc.dictionary.to_pylist(), dtype=str)
            out[name] = words[enc.indices.to_numpy(zero_copy_only=False)]
        else:
            out[name] = col.to_numpy(zero_copy_only=False)
    return out


def select(cols: Cols, mask: npt.NDArray[np.bool_]) -> Cols:
    """The rows where a mask holds.

    Parameters
    ----------
    cols : dict of str to ndarray
    mask : ndarray of bool

    Returns
    -------
    dict of str to ndarray
    """
    return {k: v[mask] for k, v in cols.items()}


def quantile(x: npt.NDArray[Any], q: float) -> float:
    """The q-quantile of the non-NaN values (inf counts: a lost case is an infinite error).

    Parameters
    ----------
    x : ndarray
    q : float
        In [0, 1].

    Returns
    -------
    float
        NaN where no value is left.
    """
    x = np.asarray(x, dtype=np.float64)
    x = x[~np.isnan(x)]
    if not x.size:
        return float("nan")
    # Interpolating between infinities gives NaN: rank them as the largest values instead.
    big = np.finfo(np.float64).max
    v = float(np.quantile(np.where(np.isinf(x), np.sign(x) * big, x), q))
    return float(np.sign(v) * np.inf) if abs(v) >= big / 2 else v


def groups(
    cols: Mapping[str, npt.NDArray[Any]],
    keys: Sequence[str],
    sel: npt.NDArray[np.bool_] | None = None,
) -> list[tuple[tuple[Any, ...], npt.NDArray[np.intp]]]:
    """Row indices per distinct key tuple, in order of first appearance.

    Parameters
    ----------
    cols : mapping of str to ndarray
    keys : sequence of str
        The columns to group by.
    sel : ndarray of bool, optional
        Only these rows.

    Returns
    -------
    list of (tuple, ndarray of intp)
    """
    idx_all = np.arange(len(cols[keys[0]])) if sel is None else np.flatnonzero(sel)
    if idx_all.size == 0:
        return []
    combined = np.zeros(idx_all.size, dtype=np.int64)
    for k in keys:
        u, inv = np.unique(cols[k][idx_all], return_inverse=True)
        combined = combined * len(u) + inv.ravel()
    _, first, inv = np.unique(combined, return_index=True, return_inverse=True)
    out = []
    for g in np.argsort(first, kind="stable"):
        members = idx_all[inv.ravel() == g]
        out.append((tuple(cols[k][members[0]] for k in keys), members))
    return out


def no_answer_share(cols: Mapping[str, npt.NDArray[Any]], idx: npt.NDArray[np.intp]) -> float:
    """Share of the rows whose exact problem has a real solution that got no answer.

    Parameters
    ----------
    cols : mapping of str to ndarray
    idx : ndarray of intp
        The rows.

    Returns
    -------
    float
        NaN where no row has a real exact solution.
    """
    real = cols["truth_status"][idx] == 0
    return float(cols["lost"][idx][real].mean()) if real.any() else float("nan")


def fmt(x: float) -> str:
    """A number for a table: three significant digits, scientific outside [0.01, 1e5).

    Parameters
    ----------
    x : float

    Returns
    -------
    str
    """
    if not np.isfinite(x):
        return "—" if np.isnan(x) else ("inf" if x > 0 else "-inf")
    if x == 0 or 1e-2 <= abs(x) < 1e5:
        return f"{x:.3g}"
    return f"{x:.2e}"


def fmt_beyond(x: float, limit: float, decimals: int | None = None) -> str:
    """A value reported as exceeding ``limit``, printed so that it visibly does.

    First as usual (:func:`fmt`, or with ``decimals`` decimals when given); where that
    does not read above the limit, with more decimals (up to 9), so that 1.047 against a
    limit of 1 reads "1.05", not "1.0", and 10.04 against 10 reads "10.04", not "10". A
    value not above the limit, or not finite, is printed the usual way.

    Parameters
    ----------
    x : float
    limit : float
    decimals : int, optional
        Fixed decimals for the usual form (default :func:`fmt`'s three significant digits).

    Returns
    -------
    str
    """
    usual = fmt(x) if decimals is None or not np.isfinite(x) else f"{x:.{decimals}f}"
    if not (np.isfinite(x) and x > limit) or float(usual) > limit:
        return usual
    for d in range(decimals or 1, 10):
        text = f"{x:.{d}f}"
        if float(text) > limit:
            return text
    return repr(float(x))
