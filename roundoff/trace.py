"""Named intermediates of an evaluation and their errors against the exact values.

Every evaluation exposes ``foot`` (the foot point, the mean of its two branches)
and ``height`` (half their distance); evaluations built on formula (12) also
expose the Cayley–Menger quantities they computed, under the names of DESIGN
§2 (``D3``, ``D4``, ``B1``, ``B2``; ``kahan`` also ``D124``, ``D134``), the
same name for the same quantity whichever way it was computed. Nothing is
computed unless asked for. Pure computation.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.api import trilaterate
from roundoff.dtypes import float_dtype, unit_roundoff
from roundoff.inputs import prepare
from roundoff.methods import get_method
from roundoff.methods._registry import tracer
from roundoff.truth import ExactSolution

FloatArray = npt.NDArray[np.float64]


def trace(
    stations: Any, ranges: Any, *, method: str, dtype: Any = "float64", compute_dtype: Any = None
) -> dict[str, npt.NDArray[Any]]:
    """The method's named intermediates: arrays of the batch shape (``foot``: (..., 3)),
    in the compute dtype."""
    dt = float_dtype(dtype, argument="dtype")
    cdt = dt if compute_dtype is None else float_dtype(compute_dtype, argument="compute_dtype")
    batch = prepare(stations, ranges, dt)
    st = batch.stations.astype(cdt)
    rg = batch.ranges.astype(cdt)
    sol = trilaterate(st, rg, method=method, dtype=cdt)
    out: dict[str, npt.NDArray[Any]] = {
        "foot": (sol.upper + sol.lower) * 0.5,
        "height": np.linalg.norm(sol.upper - sol.lower, axis=-1) * 0.5,
    }
    tr = tracer(get_method(method).name)
    if tr is not None:
        with np.errstate(all="ignore"):
            out.update(tr(st, rg))
    shape = batch.batch_shape
    return {k: np.reshape(v, (*shape, *np.shape(v)[1:])) for k, v in out.items()}


def exact_intermediates(truth: ExactSolution) -> dict[str, FloatArray]:
    """The same names' exact values (float64, correctly rounded; foot and height from the
    exact branches)."""
    up, lo = truth.to_float64()
    out = dict(truth.intermediates)
    out["foot"] = (up + lo) / 2
    out["height"] = np.linalg.norm(up - lo, axis=-1) / 2
    return out


def bits_lost(
    traced: dict[str, npt.NDArray[Any]],
    exact: dict[str, FloatArray],
    dtype: Any,
    scale: FloatArray | None = None,
) -> dict[str, FloatArray]:
    """Bits lost by each intermediate: log2(max(relative error / u, 1)).

    Scalars are compared relative to their exact value; ``foot`` and ``height``
    relative to ``scale`` (S, the coordinates' magnitude) when given, like e_u.
    """
    u = unit_roundoff(dtype)
    out: dict[str, FloatArray] = {}
    with np.errstate(all="ignore"):
        for name, value in traced.items():
            if name not in exact:
                continue
            ref = np.asarray(exact[name], dtype=np.float64)
            err = np.abs(np.asarray(value, dtype=np.float64) - ref)
            vector = name == "foot"
            if vector:
                err = err.max(axis=-1)
            if name in ("foot", "height") and scale is not None:
                rel = err / np.reshape(scale, err.shape)
            else:
                mag = np.abs(ref).max(axis=-1) if vector else np.abs(ref)
                rel = np.where(err == 0, 0.0, err / mag)
            out[name] = np.log2(np.fmax(rel / u, 1.0))
    return out


#: The intermediates of formula (12) that an attribution can replace.
REPLACEABLE = ("D3", "D4", "B1", "B2")


def attribution(
    stations: Any,
    ranges: Any,
    *,
    method: str,
    dtype: Any = "float64",
    compute_dtype: Any = None,
) -> dict[str, FloatArray]:
    """Share of the final error explained by each of D3, D4, B1, B2 (formula-(12) methods).

    The evaluation is re-assembled (formula (12) from its own intermediates)
    once as computed and once per intermediate with that one replaced by its
    exact value rounded to the compute dtype; the share is
    1 - e_u(replaced) / e_u(as computed), per case (near 1: that intermediate
    is the culprit; near 0: it is not). Raises ValueError for methods that do
    not expose these intermediates.
    """
    from roundoff.methods._common import assemble_formula12, cross, split
    from roundoff.metrics import error_in_units
    from roundoff.solution import finish
    from roundoff.truth import solve

    tr = tracer(get_method(method).name)
    dt = float_dtype(dtype, argument="dtype")
    cdt = dt if compute_dtype is None else float_dtype(compute_dtype, argument="compute_dtype")
    batch = prepare(stations, ranges, dt)
    st = batch.stations.astype(cdt)
    rg = batch.ranges.astype(cdt)
    with np.errstate(all="ignore"):
        q = tr(st, rg) if tr is not None else {}
    if not all(k in q for k in REPLACEABLE):
        raise ValueError(f"method {method!r} does not expose D3, D4, B1, B2")
    exact = solve(batch.stations, batch.ranges, dtype=dt)
    p1, p2, p3, _ = split(st, rg)
    v1, v2 = p2 - p1, p3 - p1
    n = cross(v1, v2)
    shape = batch.batch_shape

    def e_u(values: dict[str, npt.NDArray[Any]], exact_root: bool) -> FloatArray:
        root = None if exact_root or "sqrt_D4" not in values else values["sqrt_D4"]
        with np.errstate(all="ignore"):
            out = assemble_formula12(
                p1, v1, v2, n, values["D3"], values["B1"], values["B2"], values["D4"], root
            )
        sol = finish(out, batch.status, dt, shape, method, cdt)
        return error_in_units(sol, exact, batch.stations.reshape(*shape, 3, 3))

    base = e_u(q, exact_root=False)
    shares: dict[str, FloatArray] = {}
    for name in REPLACEABLE:
        replaced = dict(q)
        replaced[name] = exact.intermediates[name].reshape(-1).astype(cdt)
        with np.errstate(all="ignore"):
            shares[name] = 1 - e_u(replaced, exact_root=name == "D4") / base
    return shares
