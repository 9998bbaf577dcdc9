"""Named intermediates of an evaluation, their errors, and where the final error comes from.

Every evaluation's answer is p± = foot ± height · normal, so every evaluation (a user's too) exposes
``foot`` (the mean of its two branches), ``height`` (half their distance) and ``normal`` (the unit
vector from p- to p+). Evaluations built on formula (12) also expose the Cayley–Menger quantities
they computed, under the names of docs/math.md (``D3``, ``D4``, ``B1``, ``B2``; ``kahan`` also
``D124``, ``D134`` — the areas of identity (8) — and ``sqrt_D4`` = 6V), the same name for the same
quantity whichever way it was computed. Nothing is computed unless asked for. Pure computation.

:func:`localize` attributes the final error by replacement: the answer is
re-assembled with one intermediate replaced by its exact value (rounded to
the compute dtype), and the error that disappears is that intermediate's
share.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.api import input_status, trilaterate
from roundoff.core import portable
from roundoff.core.contract import MethodOutput
from roundoff.core.dtypes import float_dtype, unit_roundoff
from roundoff.core.inputs import prepare
from roundoff.core.solution import Solution, finish
from roundoff.methods import get_method
from roundoff.methods._common import assemble_formula12, cross, split
from roundoff.methods.registry import tracer
from roundoff.metrics import absolute_error, coordinate_scale
from roundoff.truth import ExactSolution, solve

FloatArray = npt.NDArray[np.float64]

#: Intermediates whose own error the harness records (``bits_<name>`` columns).
MEASURED = ("foot", "height", "normal", "D3", "D4", "B1", "B2", "D124", "D134", "sqrt_D4")
#: Replacements the harness records (``fixed_<name>`` columns).
FIXABLE = ("foot", "height", "normal", "D3", "D4", "B1", "B2", "B1+B2", "CM")

#: The parts every answer decomposes into: p± = foot ± height · normal.
GEOMETRIC = ("foot", "height", "normal")
#: The intermediates of formula (12) that an attribution can replace.
REPLACEABLE = ("D3", "D4", "B1", "B2")
#: Groups replaced together: identity (8)'s pair, and all four (what is left is
#: formula (12)'s own assembly).
GROUPS = {"B1+B2": ("B1", "B2"), "CM": REPLACEABLE}


def _decompose(
    upper: npt.NDArray[Any], lower: npt.NDArray[Any]
) -> tuple[npt.NDArray[Any], npt.NDArray[Any], npt.NDArray[Any]]:
    """foot (..., 3), height (...), normal (..., 3; NaN where the height is 0), in their dtype."""
    with np.errstate(all="ignore"):
        foot = (upper + lower) * 0.5
        offset = (upper - lower) * 0.5
        height = np.sqrt((offset * offset).sum(axis=-1))
        normal = np.where(height[..., None] > 0, offset / height[..., None], np.nan)
    return foot, height, normal.astype(upper.dtype, copy=False)


def trace(
    stations: Any, ranges: Any, *, method: str, dtype: Any = "float64", compute_dtype: Any = None
) -> dict[str, npt.NDArray[Any]]:
    """The method's named intermediates.

    Parameters
    ----------
    stations : array-like, shape (..., 3, 3)
    ranges : array-like, shape (..., 3)
    method : str
    dtype, compute_dtype : float32 or float64
        Data and compute dtypes (compute default ``dtype``).

    Returns
    -------
    dict of str to ndarray
        Arrays of the batch shape (``foot``: (..., 3)), in the compute dtype.
    """
    dt = float_dtype(dtype, argument="dtype")
    cdt = dt if compute_dtype is None else float_dtype(compute_dtype, argument="compute_dtype")
    batch = prepare(stations, ranges, dt)
    st = batch.stations.astype(cdt)
    rg = batch.ranges.astype(cdt)
    sol = trilaterate(st, rg, method=method, dtype=cdt)
    out: dict[str, npt.NDArray[Any]] = dict(
        zip(GEOMETRIC, _decompose(sol.upper, sol.lower), strict=True)
    )
    tr = tracer(get_method(method).name)
    if tr is not None:
        with np.errstate(all="ignore"):
            out.update(tr(st, rg))
    shape = batch.batch_shape
    return {k: np.reshape(v, (*shape, *np.shape(v)[1:])) for k, v in out.items()}


def exact_intermediates(truth: ExactSolution) -> dict[str, FloatArray]:
    """The same names' exact values in float64.

    Parameters
    ----------
    truth : ExactSolution

    Returns
    -------
    dict of str to ndarray
        See ``ExactSolution.intermediates``.
    """
    return dict(truth.intermediates)


def intermediate_bits_lost(
    traced: dict[str, npt.NDArray[Any]],
    exact: dict[str, FloatArray],
    dtype: Any,
    scale: FloatArray | None = None,
) -> dict[str, FloatArray]:
    """Bits lost by each intermediate: log2(max(relative error / u, 1)).

    Scalars are compared relative to their exact value. With ``scale`` (S, the
    coordinates' magnitude), ``foot``, ``height`` and ``normal`` are measured by
    the part of the answer's error they carry, like e_u: |Δfoot| / S,
    |Δheight| / S and height · |Δnormal| / S; without it, the normal (a unit
    vector) absolutely.

    Parameters
    ----------
    traced : dict of str to ndarray
        From :func:`trace`.
    exact : dict of str to ndarray
        From :func:`exact_intermediates`.
    dtype : float32 or float64
        The dtype the intermediates were computed in (its u).
    scale : ndarray, optional
        S per case.

    Returns
    -------
    dict of str to ndarray
    """
    u = unit_roundoff(dtype)
    out: dict[str, FloatArray] = {}
    with np.errstate(all="ignore"):
        for name, value in traced.items():
            if name not in exact:
                continue
            ref = np.asarray(exact[name], dtype=np.float64)
            err = np.abs(np.asarray(value, dtype=np.float64) - ref)
            vector = name in ("foot", "normal")
            if vector:
                err = err.max(axis=-1)
            if name in ("foot", "height") and scale is not None:
                rel = err / np.reshape(scale, err.shape)
            elif name == "normal":
                # What the direction's error does to the answer: height · |Δnormal| (of S).
                # The normal of a nearly flat answer is ill-determined and matters not.
                if scale is not None and "height" in exact:
                    h = np.asarray(exact["height"], dtype=np.float64)
                    rel = err * h / np.reshape(scale, err.shape)
                else:
                    rel = err
            else:
                mag = np.abs(ref).max(axis=-1) if vector else np.abs(ref)
                rel = np.where(err == 0, 0.0, err / mag)
            out[name] = portable.log2(np.fmax(rel / u, 1.0))
    return out


@dataclass(frozen=True)
class Localization:
    """Where an evaluation's error comes from, per case (arrays of the batch shape).

    ``e_u``: the final error as computed (docs/metrics.md#error-in-units-and-bits-lost);
    ``bits[name]``: bits lost by that intermediate itself (:func:`bits_lost`, in units of the
    compute dtype); ``fixed[name]``: the final e_u with that one intermediate replaced by its exact
    value rounded to the compute dtype (NaN where it cannot be replaced or there is no answer).
    """

    e_u: FloatArray
    bits: dict[str, FloatArray]
    fixed: dict[str, FloatArray]

    def share(self, name: str) -> FloatArray:
        """The share of the error that fixing one intermediate removes.

        Parameters
        ----------
        name : str

        Returns
        -------
        ndarray
            1 - e_u(fixed) / e_u (1: all of it; 0: none; negative: fixing it alone
            makes things worse).
        """
        with np.errstate(all="ignore"):
            return np.where(self.e_u > 0, 1 - self.fixed[name] / self.e_u, np.nan)

    def recovered(self, name: str) -> FloatArray:
        """Bits lost as computed minus bits lost with one intermediate exact.

        Parameters
        ----------
        name : str

        Returns
        -------
        ndarray
        """
        with np.errstate(all="ignore"):
            return portable.log2(np.fmax(self.e_u, 1)) - portable.log2(np.fmax(self.fixed[name], 1))


#: The final e_u of given branches and flags (the case's own truth and scale).
ErrorOf = Callable[[npt.NDArray[Any], npt.NDArray[Any], Any], FloatArray]


def _fix_geometric(
    up: npt.NDArray[Any],
    lo: npt.NDArray[Any],
    status: npt.NDArray[np.uint8],
    exact: dict[str, FloatArray],
    cdt: np.dtype[Any],
    e_u_of: ErrorOf,
) -> tuple[dict[str, npt.NDArray[Any]], dict[str, FloatArray]]:
    """The answer taken apart as foot ± height · normal, and e_u with each part exact."""
    foot, height, normal = _decompose(up, lo)
    traced: dict[str, npt.NDArray[Any]] = {"foot": foot, "height": height, "normal": normal}
    with np.errstate(all="ignore"):
        # Exact values are held correctly rounded to float64; for float32 this second
        # rounding is off by at most one float32 ulp, and only at exact midpoints.
        F = exact["foot"].astype(cdt)
        H = exact["height"].astype(cdt)
        N = exact["normal"].astype(cdt)
        offset = (up - lo) * 0.5
        direction = np.where(height[:, None] > 0, normal, N)
        lift = height[:, None] * N
        fixed = {
            "foot": e_u_of(F + offset, F - offset, status),
            "height": e_u_of(foot + H[:, None] * direction, foot - H[:, None] * direction, status),
            "normal": e_u_of(foot + lift, foot - lift, status),
        }
    return traced, fixed


def _fix_cayley_menger(
    q: dict[str, npt.NDArray[Any]],
    st: npt.NDArray[Any],
    rg: npt.NDArray[Any],
    exact: dict[str, FloatArray],
    cdt: np.dtype[Any],
    e_u_of: ErrorOf,
) -> dict[str, FloatArray]:
    """e_u of formula (12) re-assembled with each replaceable intermediate (or group) exact.

    ``q`` are the method's own D3, D4, B1, B2 (and sqrt_D4): with none replaced, the
    assembly reproduces its answer bit for bit.
    """
    p1, p2, p3, _ = split(st, rg)
    v1, v2 = p2 - p1, p3 - p1
    nv = cross(v1, v2)
    fixed = {}
    for key in (*REPLACEABLE, *GROUPS):
        values = dict(q)
        group = GROUPS.get(key, (key,))
        # An exact value beyond float32's range becomes inf there: expected.
        with np.errstate(over="ignore"):
            for k in group:
                values[k] = exact[k].astype(cdt)
        # With D4 exact, its root is taken from it too.
        root = None if "D4" in group or "sqrt_D4" not in values else values["sqrt_D4"]
        with np.errstate(all="ignore"):
            out = assemble_formula12(
                p1, v1, v2, nv, values["D3"], values["B1"], values["B2"], values["D4"], root
            )
        fixed[key] = e_u_of(out.upper, out.lower, out.status)
    return fixed


def localize(
    stations: Any,
    ranges: Any,
    *,
    method: str,
    dtype: Any = "float64",
    compute_dtype: Any = None,
    truth: ExactSolution | None = None,
    solution: Solution | None = None,
    scale: npt.NDArray[Any] | None = None,
) -> Localization:
    """Bits lost by each named intermediate and the final error with each one fixed.

    Every method is attributed over foot, height and normal (its answer taken
    apart as foot ± height · normal); methods whose tracer gives D3, D4, B1 and B2
    are also re-assembled by formula (12) with each of those exact (this
    reproduces their own answer bit for bit).

    Parameters
    ----------
    stations : array-like, shape (..., 3, 3)
    ranges : array-like, shape (..., 3)
    method : str
    dtype, compute_dtype : float32 or float64
    truth : ExactSolution, optional
    solution : Solution, optional
        Of these inputs, method and dtypes, to avoid computing them again.
    scale : ndarray, optional
        :func:`roundoff.metrics.coordinate_scale` of these stations and truth (batch
        shape), likewise.

    Returns
    -------
    Localization
    """
    dt = float_dtype(dtype, argument="dtype")
    cdt = dt if compute_dtype is None else float_dtype(compute_dtype, argument="compute_dtype")
    name = get_method(method).name
    batch = prepare(stations, ranges, dt)
    shape = batch.batch_shape
    n = batch.stations.shape[0]
    st_dt = batch.stations.reshape((*shape, 3, 3))
    rg_dt = batch.ranges.reshape((*shape, 3))
    if truth is None:
        truth = solve(st_dt, rg_dt, dtype=dt)
    if solution is None:
        solution = trilaterate(st_dt, rg_dt, method=name, dtype=dt, compute_dtype=cdt)
    st = batch.stations.astype(cdt)
    rg = batch.ranges.astype(cdt)
    # The answer in the compute dtype, before it is rounded to the data dtype.
    sol_c = solution if dt == cdt else trilaterate(st, rg, method=name, dtype=cdt)
    up = sol_c.upper.reshape(n, 3)
    lo = sol_c.lower.reshape(n, 3)
    status = sol_c.status.reshape(n).astype(np.uint8)
    tb = len(truth.batch_shape)
    exact = {k: v.reshape((n, *v.shape[tb:])) for k, v in truth.intermediates.items()}
    S = (coordinate_scale(st_dt, truth) if scale is None else np.asarray(scale)).reshape(n)
    prior = input_status(batch)
    u = unit_roundoff(dt)
    S_ = S.reshape(shape)

    def e_u_of(upper: npt.NDArray[Any], lower: npt.NDArray[Any], st_: Any) -> FloatArray:
        sol = finish(MethodOutput(upper, lower, st_), prior, dt, shape, name, cdt)
        with np.errstate(all="ignore"):
            return (absolute_error(sol, truth) / S_) / u

    traced, fixed = _fix_geometric(up, lo, status, exact, cdt, e_u_of)
    tr = tracer(name)
    if tr is not None:
        with np.errstate(all="ignore"):
            q = tr(st, rg)
        traced.update(q)
        if all(k in q for k in REPLACEABLE):
            fixed.update(
                {
                    k: v.reshape(n)
                    for k, v in _fix_cayley_menger(q, st, rg, exact, cdt, e_u_of).items()
                }
            )
    lost = intermediate_bits_lost(traced, exact, cdt, scale=S)
    with np.errstate(all="ignore"):
        e_u = (absolute_error(solution, truth) / S_) / u
    return Localization(
        e_u,
        {k: v.reshape(shape) for k, v in lost.items()},
        {k: np.asarray(v, dtype=np.float64).reshape(shape) for k, v in fixed.items()},
    )


def attribution(
    stations: Any,
    ranges: Any,
    *,
    method: str,
    dtype: Any = "float64",
    compute_dtype: Any = None,
) -> dict[str, FloatArray]:
    """Share of the final error explained by each replaceable intermediate, per case.

    Parameters
    ----------
    stations : array-like, shape (..., 3, 3)
    ranges : array-like, shape (..., 3)
    method : str
    dtype, compute_dtype : float32 or float64

    Returns
    -------
    dict of str to ndarray
        foot, height, normal for every method, and D3, D4, B1, B2 for formula-(12)
        methods: ``1 - e_u(that one exact) / e_u(as computed)`` (near 1: the
        culprit; near 0: not). See :func:`localize`.
    """
    loc = localize(stations, ranges, method=method, dtype=dtype, compute_dtype=compute_dtype)
    return {k: loc.share(k) for k in loc.fixed}
