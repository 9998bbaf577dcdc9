"""``naive``: formula (12) with every Cayley–Menger determinant expanded by cofactors.

D3, D4, B1 and B2 come from the bordered matrices of squared distances
(Thomas & Ros 2005, Section II), each determinant expanded along its first
row (:mod:`roundoff.kernels.cayley_menger`); the vectors v1, v2, v1 × v2 come from
the coordinates. This is the evaluation the paper warns about: the
expansions cancel catastrophically near both singularities.
"""

from __future__ import annotations

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.kernels.cayley_menger import cm_B1, cm_B2, cm_tetrahedron, cm_triangle
from roundoff.methods._common import assemble_formula12, cross, squared_distances
from roundoff.methods.registry import register, register_tracer


@register("naive", "formula (12), Cayley–Menger determinants by cofactor expansion")
def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches for stations (N, 3, 3) and ranges (N, 3), in their dtype."""
    p1, v1, v2, s = squared_distances(stations, ranges)
    D3 = cm_triangle(s[0], s[1], s[3])
    D4 = cm_tetrahedron(*s)
    B1 = cm_B1(*s)
    B2 = cm_B2(*s)
    return assemble_formula12(p1, v1, v2, cross(v1, v2), D3, B1, B2, D4)


@register_tracer("naive")
def trace(stations: FloatArray, ranges: FloatArray) -> dict[str, FloatArray]:
    """D3, D4, B1, B2 as this evaluation computes them, (N,) each."""
    _, _, _, s = squared_distances(stations, ranges)
    return {
        "D3": cm_triangle(s[0], s[1], s[3]),
        "D4": cm_tetrahedron(*s),
        "B1": cm_B1(*s),
        "B2": cm_B2(*s),
    }
