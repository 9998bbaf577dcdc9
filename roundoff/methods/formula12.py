"""``formula12``: formula (12) through the geometric meaning of its terms.

v1, v2, n = v1 × v2 and D3 = |n|² from the coordinates; B1, B2 and D4 from
the Gram entries v1·v1, v2·v2, v1·v2 (coordinates) and v1·w, v2·w (law of
cosines from the ranges), as DESIGN §2 writes them.
"""

from __future__ import annotations

from roundoff.methods._common import assemble_formula12, cross, dot, split
from roundoff.methods._registry import FloatArray, MethodOutput, register


def gram_quantities(
    stations: FloatArray, ranges: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """(p1, v1, v2, n, D3, B1, B2, D4) are assembled from these Gram forms.

    Returns v1, v2, n, D3, B1, B2, D4 for stations (N, 3, 3), ranges (N, 3).
    """
    p1, p2, p3 = split(stations)
    v1 = p2 - p1
    v2 = p3 - p1
    n = cross(v1, v2)
    D3 = dot(n, n)
    s12 = dot(v1, v1)
    s13 = dot(v2, v2)
    g = dot(v1, v2)
    s14 = ranges[:, 0] * ranges[:, 0]
    s24 = ranges[:, 1] * ranges[:, 1]
    s34 = ranges[:, 2] * ranges[:, 2]
    e1 = ((s12 + s14) - s24) * 0.5  # v1·w
    e2 = ((s13 + s14) - s34) * 0.5  # v2·w
    B2 = s12 * e2 - e1 * g
    B1 = g * e2 - e1 * s13
    # det Gram(v1, v2, w) expanded along its last row: s14 D3 + e1 B1 - e2 B2.
    D4 = (s14 * D3 + e1 * B1) - e2 * B2
    return v1, v2, n, D3, B1, B2, D4


@register("formula12", "formula (12) from coordinates and Gram entries (law of cosines)")
def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches for stations (N, 3, 3) and ranges (N, 3), in their dtype."""
    v1, v2, n, D3, B1, B2, D4 = gram_quantities(stations, ranges)
    return assemble_formula12(stations[:, 0, :], v1, v2, n, D3, B1, B2, D4)
