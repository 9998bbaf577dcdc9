"""``kahan``: formula (12) with Kahan's factorizations (Thomas & Ros 2005, Section V).

- D3 = 4 A² and D(p1,p2,p4), D(p1,p3,p4) by Kahan's sorted Heron formula on
  edge lengths (station edges from the coordinates, the other edges the ranges);
- D4 = 36 V² by Kahan's tetrahedron formula with his stable choice of apex,
  and sqrt(D4) = 6 V directly;
- |B2| = sqrt(D3 D(p1,p2,p4) - s12 D4), |B1| = sqrt(D3 D(p1,p3,p4) - s13 D4)
  by identity (8), with the signed D4;
- the signs of B1, B2 by the robust filter-then-exact evaluation.

Where a facial difference is negative (a face with p4 is no triangle: two
spheres do not meet) Kahan's formula is undefined; the case has no real
solution, and the signed D4 that identity (8) needs is taken from the Gram
determinant of formula (12) for those cases only.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.core.status import Status
from roundoff.kernels.factorizations import tetrahedron_kahan_factors, triangle_16_area_squared
from roundoff.kernels.signs import robust_signs
from roundoff.methods._common import assemble_formula12, cross, dot, split
from roundoff.methods.formula12 import gram_quantities
from roundoff.methods.registry import register, register_tracer


def kahan_quantities(
    stations: FloatArray, ranges: FloatArray, apex: Literal["stable", "first"] = "stable"
) -> dict[str, npt.NDArray[Any]]:
    """Kahan-factorized D3, D4, sqrt(D4), B1 and B2.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.
    apex : {"stable", "first"}
        The tetrahedron's relabelling rule
        (:func:`roundoff.kernels.factorizations.tetrahedron_volume`).

    Returns
    -------
    dict of str to ndarray
        D3, D4, sqrt_D4, B1, B2 (N,); p1, v1, v2, n (3, N); and ``tetra_ok``, where
        Kahan's formula is defined.
    """
    p1, p2, p3, r = split(stations, ranges)
    v1 = p2 - p1
    v2 = p3 - p1
    v3 = p3 - p2
    s12 = dot(v1, v1)
    s13 = dot(v2, v2)
    d12 = np.sqrt(s12)
    d13 = np.sqrt(s13)
    d23 = np.sqrt(dot(v3, v3))
    r1, r2, r3 = r[0], r[1], r[2]
    D3 = triangle_16_area_squared(d12, d13, d23) * 0.25
    D124 = triangle_16_area_squared(d12, r1, r2) * 0.25
    D134 = triangle_16_area_squared(d13, r1, r3) * 0.25
    # Tetrahedron p1 p2 p3 p4 with apex p4: u, v, w = r1, r2, r3 and
    # U, V, W = |p2 p3|, |p3 p1|, |p1 p2|.
    P, uvw, tetra_ok = tetrahedron_kahan_factors(r1, r2, r3, d23, d13, d12, apex=apex)
    # 36 V² = P / (1024 (uvw)²) and 6 V = sqrt(P) / (32 uvw), since 192² = 36 · 1024.
    D4 = P / ((uvw * uvw) * 1024)
    sqrt_D4 = np.sqrt(np.where(tetra_ok, np.maximum(P, 0), 0)) / (uvw * 32)
    if not tetra_ok.all():
        D4_gram = gram_quantities(stations, ranges).D4
        D4 = np.where(tetra_ok, D4, D4_gram)
    B2_abs = np.sqrt(np.maximum(D3 * D124 - s12 * D4, 0))
    B1_abs = np.sqrt(np.maximum(D3 * D134 - s13 * D4, 0))
    sign_B1, sign_B2, _, _ = robust_signs(stations, ranges)
    B1 = B1_abs * sign_B1
    B2 = B2_abs * sign_B2
    return {
        "D124": D124,
        "D134": D134,
        "p1": p1,
        "v1": v1,
        "v2": v2,
        "n": cross(v1, v2),
        "D3": D3,
        "D4": D4,
        "sqrt_D4": sqrt_D4,
        "B1": B1,
        "B2": B2,
        "tetra_ok": tetra_ok,
    }


def evaluate_with_apex(
    stations: FloatArray, ranges: FloatArray, apex: Literal["stable", "first"]
) -> MethodOutput:
    """The ``kahan`` evaluation with a chosen apex rule.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.
    apex : {"stable", "first"}
        "first" always takes p4 as the apex, as most shipped code does.

    Returns
    -------
    MethodOutput
        upper, lower (N, 3) in the compute dtype (branch order:
        docs/math.md#formula-12-and-the-branch-order) and the (N,) flags the evaluation
        decides itself.
    """
    q = kahan_quantities(stations, ranges, apex)
    D4 = q["D4"]
    out = assemble_formula12(
        q["p1"], q["v1"], q["v2"], q["n"], q["D3"], q["B1"], q["B2"], D4, q["sqrt_D4"]
    )
    # No tetrahedron at all: no real solution (sqrt_D4 = 0 put both at the foot point).
    out.status[~q["tetra_ok"] & (out.status == 0)] |= int(Status.NO_REAL_SOLUTION)
    return out


# Kahan's tetrahedron product P = (192 uvw V)² has degree 12 in the lengths.
@register(
    "kahan",
    "formula (12) with Kahan's area/volume factorizations, identity (8), robust signs",
    degree=12,
    compiled=True,
)
def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches of formula (12) with Kahan's factorized area and volume.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    MethodOutput
        upper, lower (N, 3) in the compute dtype (branch order:
        docs/math.md#formula-12-and-the-branch-order) and the (N,) flags the evaluation
        decides itself.
    """
    return evaluate_with_apex(stations, ranges, "stable")


@register_tracer("kahan")
def trace(stations: FloatArray, ranges: FloatArray) -> dict[str, FloatArray]:
    """D3, D4, B1, B2, the areas of identity (8) D124 = D(p1,p2,p4) and D134, and
    sqrt_D4 = 6V from the tetrahedron formula.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    dict of str to ndarray
        The named intermediates, (N,) each, computed by the evaluation's own code.
    """
    q = kahan_quantities(stations, ranges)
    return {k: q[k] for k in ("D3", "D4", "B1", "B2", "D124", "D134", "sqrt_D4")}
