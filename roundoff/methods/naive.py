"""``naive``: formula (12) with every Cayley–Menger determinant expanded by cofactors.

D3, D4, B1 and B2 come from the bordered matrices of squared distances
(Thomas & Ros 2005, Section II), each determinant expanded along its first
row (:mod:`roundoff.cayley_menger`); the vectors v1, v2, v1 × v2 come from
the coordinates. This is the evaluation the paper warns about: the
expansions cancel catastrophically near both singularities.
"""

from __future__ import annotations

from roundoff.cayley_menger import cm_B1, cm_B2, cm_tetrahedron, cm_triangle
from roundoff.methods._common import assemble_formula12, cross, dot, split
from roundoff.methods._registry import FloatArray, MethodOutput, register


@register("naive", "formula (12), Cayley–Menger determinants by cofactor expansion")
def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches for stations (N, 3, 3) and ranges (N, 3), in their dtype."""
    p1, p2, p3, r = split(stations, ranges)
    v1 = p2 - p1
    v2 = p3 - p1
    v3 = p3 - p2
    s12, s13, s23 = dot(v1, v1), dot(v2, v2), dot(v3, v3)
    s14, s24, s34 = r[0] * r[0], r[1] * r[1], r[2] * r[2]
    D3 = cm_triangle(s12, s13, s23)
    D4 = cm_tetrahedron(s12, s13, s14, s23, s24, s34)
    B1 = cm_B1(s12, s13, s14, s23, s24, s34)
    B2 = cm_B2(s12, s13, s14, s23, s24, s34)
    return assemble_formula12(p1, v1, v2, cross(v1, v2), D3, B1, B2, D4)
