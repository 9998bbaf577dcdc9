"""``multilaterate``: the one entry point of every multi-station solver."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core.contract import MethodOutput
from roundoff.core.dtypes import float_dtype
from roundoff.core.inputs import prepare_multi, prepare_sigma, station_weights
from roundoff.core.solution import Solution, finish
from roundoff.core.status import MULTI_STATUS_DTYPE, Status
from roundoff.multi._common import register_twins
from roundoff.multi.registry import (
    MultiMethod,
    MultiOutput,
    get_multi_method,
    multi_method_names,
)
from roundoff.multi.side import resolve_side

#: The solver used when none is named: the one the committed report names for n ≥ 4
#: stations in float64 (recommended, or closest to the rule when none meets it);
#: tests/test_multi.py keeps the two consistent.
DEFAULT_MULTI_METHOD = "compensated_newton"


@dataclass(frozen=True)
class MultiSolution(Solution):
    """A :class:`roundoff.Solution` for n stations, with what was minimized.

    ``objective``: the objective the solver minimized; ``triple``: (..., 3) station
    indices where the solver used three of them (``best_triple``), else None.
    """

    objective: str = "squared"
    triple: npt.NDArray[np.int64] | None = None


#: Cases whose largest coordinate or range is beyond 2^±band are solved scaled by an exact
#: power of two to magnitude 1 (and their answers scaled back): the solvers' squares and
#: fourth powers overflow or underflow further out (linear answered OK with (0, 0, 0) at
#: 2^-600 in float64 and 2^-100 in float32). Measured on a 5-station case, eigen,
#: gauss_newton and newton stay right unscaled up to 2^±42 (float32) and 2^±342 (float64),
#: linear to 2^±62 and 2^±510; the bands are inside those (srls is scale-dependent by
#: construction, its A = [-2a, 1] mixing lengths and 1). Inside them nothing is scaled:
#: every answer is as before, bit for bit.
SCALE_BAND = {"float32": 32, "float64": 256}


def _normalized(
    st: npt.NDArray[Any], rg: npt.NDArray[Any]
) -> tuple[npt.NDArray[Any], npt.NDArray[Any], npt.NDArray[np.int32] | None]:
    """Cases outside :data:`SCALE_BAND` scaled by 2^-e (e the exponent of their largest
    magnitude), exactly; the others as they are. Returns the shifts e (None: none)."""
    band = SCALE_BAND[st.dtype.name]
    one = np.asarray(1.0, st.dtype)
    lo, hi = np.ldexp(one, -band - 1), np.ldexp(one, band)
    with np.errstate(invalid="ignore"):
        # Every case inside the band for sure (whole-batch reductions; the smallest
        # range, then each case's largest, bounds its largest magnitude from below):
        # nothing to scale.
        if max(st.max(), -st.min(), rg.max()) < hi and (
            rg.min() >= lo or rg.max(axis=1).min() >= lo
        ):
            return st, rg, None
        sflat = st.reshape(st.shape[0], -1)
        big = np.fmax(np.fmax(sflat.max(axis=1), -sflat.min(axis=1)), np.abs(rg).max(axis=1))
    _, e = np.frexp(np.where(np.isfinite(big) & (big > 0), big, 1))
    outside = (e > band) | (e < -band)
    if not outside.any():
        return st, rg, None
    shift = np.where(outside, e, 0).astype(np.int32)
    return np.ldexp(st, -shift[:, None, None]), np.ldexp(rg, -shift[:, None]), shift


def _solved(
    m: MultiMethod, st: npt.NDArray[Any], rg: npt.NDArray[Any], obj: str, weights: Any
) -> MultiOutput:
    """The solver on the batch: cases whose weights are all 1 without weights (so an
    answer is a function of its own case, whatever else the batch holds), the others
    with them."""
    if weights is None:
        return m.solve(st, rg, obj)
    heavy = ~(weights == 1).all(axis=1)
    if heavy.all():
        return m.solve(st, rg, obj, weights=weights)
    if not heavy.any():
        return m.solve(st, rg, obj)
    plain = m.solve(st[~heavy], rg[~heavy], obj)
    held = m.solve(st[heavy], rg[heavy], obj, weights=weights[heavy])
    N = st.shape[0]
    parts = []
    for a, b in zip(plain[:3], held[:3], strict=True):
        out = np.empty((N, *a.shape[1:]), dtype=np.result_type(a.dtype, b.dtype))
        out[~heavy], out[heavy] = a, b
        parts.append(out)
    triple = None
    if plain.triple is not None and held.triple is not None:
        triple = np.empty((N, 3), dtype=np.int64)
        triple[~heavy], triple[heavy] = plain.triple, held.triple
    return MultiOutput(parts[0], parts[1], parts[2], triple)


def _refused(batch: Any, bad: npt.NDArray[np.bool_]) -> Any:
    """The batch with INVALID_INPUT for the cases whose σ mix zero and positive values
    (solved on the input checks' placeholder case, as any rejected input)."""
    import dataclasses

    from roundoff.core.inputs import _placeholder_multi

    status = batch.status.copy()
    status[bad] |= int(Status.INVALID_INPUT)
    st, rg = batch.stations.copy(), batch.ranges.copy()
    st[bad], rg[bad] = _placeholder_multi(rg.shape[1], batch.dtype)
    return dataclasses.replace(batch, stations=st, ranges=rg, status=status)


def multilaterate(
    stations: Any,
    ranges: Any,
    *,
    method: str | MultiMethod = DEFAULT_MULTI_METHOD,
    objective: str | None = None,
    dtype: Any = "float64",
    compute_dtype: Any | None = None,
    sigma: Any = None,
) -> MultiSolution:
    """Locate a point from its ranges to n ≥ 3 stations by least squares.

    Parameters
    ----------
    stations : array-like, shape (..., n, 3)
        Station positions (any length unit).
    ranges : array-like, shape (..., n)
        Measured ranges (same unit). Batch shapes broadcast.
    method : str
        A name from :func:`roundoff.multi_method_names`.
    objective : str, optional
        What to minimize, among the method's objectives (default its first):
        "range" Σ(‖x − aᵢ‖ − rᵢ)², "squared" Σ(‖x − aᵢ‖² − rᵢ²)², or the fixed one of
        a closed form ("linear", "linear_centred", "triple").
    dtype : float32 or float64
        Data precision: inputs are rounded to it, outputs are in it.
    compute_dtype : float32 or float64, optional
        Precision of the computation (default ``dtype``).
    sigma : array-like, optional
        The range noise's standard deviation (same unit): a scalar, or per station
        (..., n). Given, the side test runs (:mod:`roundoff.multi.side`): where the
        minima on the two sides of nearly coplanar stations explain the ranges within
        what σ distinguishes, AMBIGUOUS_SIDE and both. Where a case's σᵢ differ, the
        objective is weighted, Σwᵢρᵢ² with wᵢ ∝ 1/σᵢ²
        (:func:`roundoff.core.inputs.station_weights`), by the solvers that weigh
        (``MultiMethod.weighted``; another raises ValueError); a case mixing σᵢ = 0
        with σⱼ > 0 is INVALID_INPUT. None: no side test, no weights.

    Returns
    -------
    MultiSolution
        ``upper``/``lower`` (..., 3) — equal unless COPLANAR_STATIONS or AMBIGUOUS_SIDE
        gives the two mirror minimizers — and ``status`` (...), uint16.

    Examples
    --------
    >>> import numpy as np, roundoff
    >>> st = [[0, 0, 0], [4, 0, 0], [0, 4, 0], [0, 0, 4]]
    >>> p = np.array([1.0, 2.0, 3.0])
    >>> sol = roundoff.multilaterate(st, np.linalg.norm(np.array(st) - p, axis=1))
    >>> np.round(sol.upper, 12).tolist(), int(sol.status)
    ([1.0, 2.0, 3.0], 0)
    """
    m = get_multi_method(method)
    obj = m.objectives[0] if objective is None else objective
    if obj not in m.objectives:
        raise ValueError(f"method {m.name!r} minimizes {m.objectives}, not objective {obj!r}")
    dt = float_dtype(dtype, argument="dtype")
    cdt = dt if compute_dtype is None else float_dtype(compute_dtype, argument="compute_dtype")
    if cdt.name not in m.compute_dtypes:
        raise ValueError(f"method {m.name!r} computes in {m.compute_dtypes} only, not {cdt.name}")
    register_twins()
    batch = prepare_multi(stations, ranges, dt)
    n = batch.ranges.shape[1]
    sig = prepare_sigma(sigma, batch.batch_shape, n) if sigma is not None else None
    weights, bad = station_weights(sig, dt) if sig is not None else (None, None)
    if weights is not None and not m.weighted:
        weighing = [k for k in multi_method_names() if get_multi_method(k).weighted]
        raise ValueError(
            f"method {m.name!r} does not weigh its stations, and sigma differs between "
            f"them; the methods that do: {weighing}"
        )
    if bad is not None and bad.any():
        batch = _refused(batch, bad)
    st, rg = batch.stations.astype(cdt, copy=False), batch.ranges.astype(cdt, copy=False)
    if st.shape[0] == 0:
        # An empty batch: nothing to solve (the solvers' batched algebra needs a case).
        empty = np.empty((0, 3), dtype=cdt)
        triple = np.empty((0, 3), dtype=np.int64) if obj == "triple" else None
        out = MultiOutput(empty, empty.copy(), np.zeros(0, dtype=MULTI_STATUS_DTYPE), triple)
    else:
        st, rg, shift = _normalized(st, rg)
        with np.errstate(all="ignore"):
            wt = None if weights is None else weights.astype(cdt)
            out = _solved(m, st, rg, obj, wt)
            if sig is not None:
                # σ scaled as the case was (exactly, by the same power of two).
                s_c = sig if shift is None else np.ldexp(sig, -shift[:, None])
                out = resolve_side(st, rg, out, s_c.astype(cdt), m.side_refine, wt)
        if shift is not None:
            up = np.ldexp(out.upper, shift[:, None]).astype(cdt, copy=False)
            lo = np.ldexp(out.lower, shift[:, None]).astype(cdt, copy=False)
            out = MultiOutput(up, lo, out.status, out.triple)
    base = finish(
        MethodOutput(out.upper, out.lower, out.status.astype(MULTI_STATUS_DTYPE)),
        batch.status.astype(MULTI_STATUS_DTYPE),
        dt,
        batch.batch_shape,
        m.name,
        cdt,
    )
    triple = None if out.triple is None else out.triple.reshape(*batch.batch_shape, 3)
    return MultiSolution(
        base.upper,
        base.lower,
        base.status,
        base.method,
        base.dtype,
        base.compute_dtype,
        obj,
        triple,
    )
