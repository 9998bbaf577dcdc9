"""Reading a results table (:data:`roundoff.harness.SCHEMA`): columns, selections,
groups and quantiles — shared by the analyses (recommend, where) and the report.

Pure functions of arrays: no I/O.
"""

from __future__ import annotations

import math
import weakref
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
        codes = None
        if pa.types.is_string(col.type) or pa.types.is_large_string(col.type):
            enc = col.combine_chunks().dictionary_encode()
            words = np.array(enc.dictionary.to_pylist(), dtype=str)
            # The dictionary sorted, so that the codes are :func:`distinct`'s.
            order = np.argsort(words, kind="stable")
            rank = np.empty(order.size, dtype=np.int64)
            rank[order] = np.arange(order.size)
            codes = rank[enc.indices.to_numpy(zero_copy_only=False)]
            words = words[order]
            out[name] = words[codes]
        else:
            out[name] = col.to_numpy(zero_copy_only=False)
        # Read-only: the table's columns are data, and :func:`distinct` keeps their codes.
        out[name].flags.writeable = False
        if codes is not None:
            _keep(out[name], words, codes)
    return out


def select(cols: Cols, mask: npt.NDArray[Any]) -> Cols:
    """The rows where a mask holds (or the rows given).

    Parameters
    ----------
    cols : dict of str to ndarray
    mask : ndarray of bool or intp
        The rows (a mask, or indices).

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
    return float(quantiles(x, (q,))[0])


def quantile_cases(x: npt.NDArray[Any]) -> int:
    """How many values :func:`quantile` reads in ``x``: the non-NaN ones (a case judged by
    status alone has NaN bits and is not among them).

    Parameters
    ----------
    x : ndarray

    Returns
    -------
    int
    """
    return int(np.count_nonzero(~np.isnan(np.asarray(x, dtype=np.float64))))


def quantiles(x: npt.NDArray[Any], qs: Sequence[float]) -> npt.NDArray[np.float64]:
    """:func:`quantile` at several q at once (one pass; the same values as one call per q).

    Parameters
    ----------
    x : ndarray
    qs : sequence of float
        Each in [0, 1].

    Returns
    -------
    ndarray of float64, shape (len(qs),)
    """
    x = np.asarray(x, dtype=np.float64)
    x = x[~np.isnan(x)]
    n = x.size
    if not n:
        return np.full(len(qs), np.nan)
    # numpy's default ("linear") quantile written out, its arithmetic step for step in
    # binary64 (the same bits, tests/test_metrics.py) without its per-call overhead, which
    # dominated a report's tables (some ten thousand calls on small groups). Interpolating
    # between infinities gives NaN: they rank as the largest finite values instead.
    big = float(np.finfo(np.float64).max)
    picks = []
    for q in qs:
        virtual = (n - 1) * float(q)
        lo = math.floor(virtual)
        if virtual >= n - 1:
            picks.append((n - 1, n - 1, virtual - lo))
        else:
            picks.append((max(lo, 0), min(lo + 1, n - 1), virtual - lo))
    x = np.partition(x, sorted({i for p in picks for i in p[:2]}))
    out = np.empty(len(qs))
    for k, (lo, hi, gamma) in enumerate(picks):
        a, b = (max(-big, min(big, float(x[i]))) for i in (lo, hi))
        diff = b - a
        v = b - diff * (1 - gamma) if gamma >= 0.5 else a + diff * gamma
        out[k] = math.copysign(math.inf, v) if abs(v) >= big / 2 else v
    return out


#: Each read-only column's distinct values and codes, by the array's id (checked through a
#: weak reference, so a new array at a recycled address is factorized afresh). A report
#: groups and compares the same few columns of millions of rows dozens of times; sorting
#: and comparing strings dominates otherwise. A writeable array could change after its
#: codes were kept: never kept.
_CODES: dict[int, tuple[weakref.ref[Any], npt.NDArray[Any], npt.NDArray[np.int64]]] = {}


def _keep(a: npt.NDArray[Any], values: npt.NDArray[Any], codes: npt.NDArray[np.int64]) -> None:
    """Remember a read-only array's distinct values and codes."""
    if a.flags.writeable:
        return
    for key in [k for k, v in _CODES.items() if v[0]() is None]:
        del _CODES[key]
    try:
        _CODES[id(a)] = (weakref.ref(a), values, codes)
    except TypeError:  # not weakly referenceable: not kept
        pass


def distinct(a: npt.NDArray[Any]) -> tuple[npt.NDArray[Any], npt.NDArray[np.int64]]:
    """A column's distinct values, sorted, and each element's code (its value's index).

    Parameters
    ----------
    a : ndarray, shape (N,)

    Returns
    -------
    values : ndarray, shape (K,)
        ``np.unique(a)``.
    codes : ndarray of int64, shape (N,)
        ``values[codes]`` is ``a``; computed once per read-only column.
    """
    hit = _CODES.get(id(a))
    if hit is not None and hit[0]() is a:
        return hit[1], hit[2]
    values, inv = np.unique(a, return_inverse=True)
    codes = inv.ravel().astype(np.int64)
    _keep(a, values, codes)
    return values, codes


def first_seen(a: npt.NDArray[Any], sel: npt.NDArray[Any] | None = None) -> list[Any]:
    """A column's distinct values in order of first appearance (``dict.fromkeys(a.tolist())``).

    Parameters
    ----------
    a : ndarray, shape (N,)
    sel : ndarray of bool or intp, optional
        Only these rows.

    Returns
    -------
    list
        Python scalars, as ``tolist`` gives them.
    """
    values, codes = distinct(a)
    picked = codes if sel is None else codes[sel]
    first = np.full(values.size, picked.size, dtype=np.int64)
    np.minimum.at(first, picked, np.arange(picked.size))
    present = np.flatnonzero(first < picked.size)
    out: list[Any] = values[present[np.argsort(first[present], kind="stable")]].tolist()
    return out


def equal(a: npt.NDArray[Any], value: Any) -> npt.NDArray[np.bool_]:
    """``a == value`` through the column's codes (a comparison of integers, not strings).

    Parameters
    ----------
    a : ndarray, shape (N,)
    value : scalar

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    values, codes = distinct(a)
    k = int(np.searchsorted(values, value))
    if k < values.size and values[k] == value:
        return codes == k
    return np.zeros(a.shape, dtype=bool)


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
    sel : ndarray of bool or intp, optional
        Only these rows (a mask, or ascending indices).

    Returns
    -------
    list of (tuple, ndarray of intp)
    """
    if sel is None:
        idx_all = np.arange(len(cols[keys[0]]))
    else:
        sel = np.asarray(sel)
        idx_all = np.flatnonzero(sel) if sel.dtype == bool else sel.astype(np.intp)
    if idx_all.size == 0:
        return []
    combined = np.zeros(idx_all.size, dtype=np.int64)
    for k in keys:
        values, codes = distinct(cols[k])
        combined = combined * values.size + codes[idx_all]
    _, first, inv = np.unique(combined, return_index=True, return_inverse=True)
    inv = inv.ravel()
    # One stable sort splits every group at once, each group's rows in ascending order
    # (one comparison pass per group would cost rows × groups).
    members_of = np.split(idx_all[np.argsort(inv, kind="stable")], np.cumsum(np.bincount(inv))[:-1])
    out = []
    for g in np.argsort(first, kind="stable"):
        members = members_of[g]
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


#: A p99 from fewer cases than this is printed with its count: the 99th percentile of
#: fewer than 1000 cases rests on fewer than ten of them.
P99_MIN_CASES = 1000


def with_count(text: str, n: int) -> str:
    """A printed p99, marked with the number of cases it comes from where that is below
    :data:`P99_MIN_CASES` (and above 0: from no case there is no p99 to qualify).

    Parameters
    ----------
    text : str
        The formatted value.
    n : int
        Its cases.

    Returns
    -------
    str
        ``text``, or ``"text (n = 120)"``.
    """
    return text if n >= P99_MIN_CASES or n == 0 else f"{text} (n = {n})"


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
