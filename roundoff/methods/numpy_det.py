"""``numpy_det``: formula (12) with ``numpy.linalg.det`` (LU) on the bordered matrices.

What a user gets by typing the Cayley–Menger determinants into numpy
(baseline). LAPACK's getrf runs in the array's dtype: float32 stays float32.
"""

from __future__ import annotations

import numpy as np

from roundoff.methods._common import assemble_formula12, cross, dot, split
from roundoff.methods._registry import FloatArray, MethodOutput, register


def _bordered(blocks: list[list[FloatArray]]) -> FloatArray:
    n = blocks[0][0].shape[0]
    k = len(blocks)
    dt = blocks[0][0].dtype
    m = np.ones((n, k + 1, k + 1), dtype=dt)
    m[:, 0, 0] = 0
    for i, row in enumerate(blocks):
        for j, x in enumerate(row):
            m[:, i + 1, j + 1] = x
    return m


@register("numpy_det", "formula (12), numpy.linalg.det on bordered matrices — baseline",
          faithful=False)
def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches for stations (N, 3, 3) and ranges (N, 3), in their dtype."""
    p1, p2, p3 = split(stations)
    v1 = p2 - p1
    v2 = p3 - p1
    v3 = p3 - p2
    s12, s13, s23 = dot(v1, v1), dot(v2, v2), dot(v3, v3)
    s14 = ranges[:, 0] * ranges[:, 0]
    s24 = ranges[:, 1] * ranges[:, 1]
    s34 = ranges[:, 2] * ranges[:, 2]
    z = np.zeros_like(s12)
    D3 = np.linalg.det(_bordered([[z, s12, s13], [s12, z, s23], [s13, s23, z]])) * -0.25
    B2 = np.linalg.det(_bordered([[z, s12, s14], [s12, z, s24], [s13, s23, s34]])) * -0.25
    B1 = np.linalg.det(_bordered([[z, s13, s14], [s12, s23, s24], [s13, z, s34]])) * -0.25
    D4 = (
        np.linalg.det(
            _bordered(
                [[z, s12, s13, s14], [s12, z, s23, s24], [s13, s23, z, s34], [s14, s24, s34, z]]
            )
        )
        * 0.125
    )
    return assemble_formula12(p1, v1, v2, cross(v1, v2), D3, B1, B2, D4)
