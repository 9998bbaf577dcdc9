"""A deterministic cost per solve: floating-point operations counted, not timed.

Timings vary from run to run and from machine to machine; a recommendation that
depended on them would not be reproducible (docs/metrics.md#cost). So the decisions use
the number of elementwise numpy operations an evaluation performs per case —
every application of a ufunc to one element (+, -, ×, /, sqrt, comparisons,
abs, frexp, ...), counted by running the method on an array type that tallies
them, on a fixed seeded batch of well-shaped cases. Data movement (stack,
where, take) is not counted; a determinant of an n × n matrix
(:func:`roundoff.core.portable.det`, ``numpy_det``'s) counts the 2n³/3 operations of
its LU factorization. An evaluation whose arrays leave
the counting type (a compiled user solver, scipy) is "not counted" (NaN).

Pure computation: no I/O.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from roundoff.core import portable
from roundoff.methods import get_method

#: Cases of the counting batch (branch-free evaluations count the same per case for any).
COUNT_CASES = 64


class _Tally:
    def __init__(self) -> None:
        self.ops = 0.0


_current: list[_Tally] = []


class CountingArray(np.ndarray):
    """An ndarray that adds the elements of every ufunc it takes part in to the tally."""

    def __array_ufunc__(self, ufunc: Any, method: str, *inputs: Any, **kwargs: Any) -> Any:
        args = [np.asarray(x) if isinstance(x, CountingArray) else x for x in inputs]
        if "out" in kwargs:
            kwargs["out"] = tuple(
                np.asarray(o) if isinstance(o, CountingArray) else o for o in kwargs["out"]
            )
        out = getattr(ufunc, method)(*args, **kwargs)
        if _current:
            if method == "__call__":
                first = out[0] if isinstance(out, tuple) else out
                _current[-1].ops += float(np.size(first)) * max(ufunc.nout, 1)
            elif method in ("reduce", "accumulate"):
                _current[-1].ops += float(np.size(args[0]))
        return _wrap(out)

    def __array_function__(self, func: Any, types: Any, args: Any, kwargs: Any) -> Any:
        out = super().__array_function__(func, tuple(np.ndarray for _ in types), args, kwargs)
        return _wrap(out)


def _wrap(x: Any) -> Any:
    if isinstance(x, tuple):
        return tuple(_wrap(v) for v in x)
    if isinstance(x, list):
        return [_wrap(v) for v in x]
    if isinstance(x, np.ndarray) and not isinstance(x, CountingArray) and x.dtype.kind == "f":
        return x.view(CountingArray)
    return x


def counting_batch(dtype: Any, n: int = COUNT_CASES, seed: int = 0) -> tuple[Any, Any]:
    """The fixed batch the operation counts (and timings) are taken on.

    Parameters
    ----------
    dtype : float32 or float64
    n : int
        Cases.
    seed : int

    Returns
    -------
    tuple of ndarray
        Well-shaped stations (n, 3, 3) and ranges (n, 3).
    """
    rng = np.random.default_rng(seed)
    st = np.zeros((n, 3, 3))
    st[:, 1, 0] = portable.uniform(rng, 0.8, 1.2, n)
    st[:, 2, :2] = portable.uniform(rng, 0.2, 0.8, (n, 2))
    pt = portable.uniform(rng, 0.0, 1.0, (n, 3)) + [0, 0, 0.5]
    rg = portable.norm(st - pt[:, None, :], axis=2)
    return st.astype(dtype), rg.astype(dtype)


def operation_count(method: str, dtype: Any = "float64") -> float:
    """Elementwise floating-point operations per solve of a method.

    Parameters
    ----------
    method : str
    dtype : float32 or float64

    Returns
    -------
    float
        NaN where the method's arithmetic escapes the counting array.
    """
    return _counted(get_method(method).numpy_form, np.dtype(dtype).name)


@functools.lru_cache(maxsize=256)
def _counted(numpy_form: Any, dtype: str) -> float:
    # A pure function of the method's numpy form (a report counts each once, and a
    # report's tables regenerated one by one in a process count none again).
    st, rg = counting_batch(dtype)
    tally = _Tally()
    _current.append(tally)
    det = portable.det

    def counted_det(a: Any) -> Any:
        # LU of each n × n matrix: 2n³/3 operations (as numpy's det, one call).
        arr = np.asarray(a)
        n = arr.shape[-1]
        tally.ops += float(arr.size // (n * n)) * 2.0 * (n * n * n) / 3.0
        return _wrap(det(arr))

    portable.det = counted_det  # type: ignore[assignment]
    try:
        with np.errstate(all="ignore"):
            out = numpy_form(st.view(CountingArray), rg.view(CountingArray))
    finally:
        portable.det = det
        _current.pop()
    upper = out[0]
    if not isinstance(upper, CountingArray) or tally.ops == 0:
        return float("nan")
    return tally.ops / st.shape[0]


def operation_counts(
    methods: list[str], dtypes: tuple[str, ...] = ("float32", "float64")
) -> dict[str, dict[str, float]]:
    """:func:`operation_count` for each method and dtype.

    Parameters
    ----------
    methods : list of str
    dtypes : tuple of str

    Returns
    -------
    dict
        method → dtype → operations per solve.
    """
    return {m: {d: operation_count(m, d) for d in dtypes} for m in methods}
