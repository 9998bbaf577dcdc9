"""``formula12``: formula (12) through the geometric meaning of its terms.

v1, v2, n = v1 × v2 and D3 = |n|² from the coordinates; B1, B2 and D4 from
the Gram entries v1·v1, v2·v2, v1·v2 (coordinates) and v1·w, v2·w (law of
cosines from the ranges), as docs/math.md writes them.
"""

from __future__ import annotations

from typing import NamedTuple

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.methods._common import assemble_formula12, cross, dot, split
from roundoff.methods.registry import register, register_tracer


class GramQuantities(NamedTuple):
    """Formula (12)'s terms from Gram entries; vectors (3, N), scalars (N,)."""

    p1: FloatArray
    v1: FloatArray
    v2: FloatArray
    n: FloatArray
    D3: FloatArray
    B1: FloatArray
    B2: FloatArray
    D4: FloatArray


def gram_quantities(stations: FloatArray, ranges: FloatArray) -> GramQuantities:
    """The terms of formula (12) from coordinates and Gram entries.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    GramQuantities
        p1, v1, v2, n (3, N) and D3, B1, B2, D4 (N,).
    """
    p1, p2, p3, r = split(stations, ranges)
    v1 = p2 - p1
    v2 = p3 - p1
    n = cross(v1, v2)
    D3 = dot(n, n)
    s12 = dot(v1, v1)
    s13 = dot(v2, v2)
    g = dot(v1, v2)
    s14, s24, s34 = r[0] * r[0], r[1] * r[1], r[2] * r[2]
    e1 = ((s12 + s14) - s24) * 0.5  # v1·w
    e2 = ((s13 + s14) - s34) * 0.5  # v2·w
    B2 = s12 * e2 - e1 * g
    B1 = g * e2 - e1 * s13
    # det Gram(v1, v2, w) expanded along its last row: s14 D3 + e1 B1 - e2 B2.
    D4 = (s14 * D3 + e1 * B1) - e2 * B2
    return GramQuantities(p1, v1, v2, n, D3, B1, B2, D4)


@register(
    "formula12", "formula (12) from coordinates and Gram entries (law of cosines)", compiled=True
)
def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches of formula (12) from Gram entries (law of cosines).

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
    return assemble_formula12(*gram_quantities(stations, ranges))


@register_tracer("formula12")
def trace(stations: FloatArray, ranges: FloatArray) -> dict[str, FloatArray]:
    """D3, D4, B1, B2 as :func:`evaluate` computes them.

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
    q = gram_quantities(stations, ranges)
    return {"D3": q.D3, "D4": q.D4, "B1": q.B1, "B2": q.B2}
