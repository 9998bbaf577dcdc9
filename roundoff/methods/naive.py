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


def determinants(stations: FloatArray, ranges: FloatArray) -> dict[str, FloatArray]:
    """The four Cayley–Menger determinants by cofactor expansion, and the vectors.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    dict of str to ndarray
        ``D3``, ``D4``, ``B1``, ``B2`` (N,) as this evaluation computes them, and
        ``p1``, ``v1``, ``v2`` (3, N) for the assembly.
    """
    p1, v1, v2, s = squared_distances(stations, ranges)
    return {
        "p1": p1,
        "v1": v1,
        "v2": v2,
        "D3": cm_triangle(s[0], s[1], s[3]),
        "D4": cm_tetrahedron(*s),
        "B1": cm_B1(*s),
        "B2": cm_B2(*s),
    }


@register("naive", "formula (12), Cayley–Menger determinants by cofactor expansion", compiled=True)
def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches of formula (12) with the expanded determinants.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    MethodOutput
        upper, lower (N, 3) and the status flags this evaluation decides.
    """
    d = determinants(stations, ranges)
    v1, v2 = d["v1"], d["v2"]
    return assemble_formula12(d["p1"], v1, v2, cross(v1, v2), d["D3"], d["B1"], d["B2"], d["D4"])


@register_tracer("naive")
def trace(stations: FloatArray, ranges: FloatArray) -> dict[str, FloatArray]:
    """The named intermediates of :func:`evaluate`, computed by the same code.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    dict of str to ndarray
        D3, D4, B1, B2, (N,) each.
    """
    d = determinants(stations, ranges)
    return {k: d[k] for k in ("D3", "D4", "B1", "B2")}
