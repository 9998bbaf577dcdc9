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
