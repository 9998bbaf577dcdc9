"""``compensated``: ``stable``'s algorithm in double-word arithmetic of the working precision.

For hardware with float32 and nothing wider: every step of ``stable`` (exact
power-of-two scaling, differences of the coordinates, the frame, the
in-plane coordinates, the height) is carried as a pair of working-precision
numbers with error-free transformations (TwoSum; TwoProduct by Dekker's
splitting, as numpy has no fused multiply-add), so pure float32 arithmetic
gives close to a float64 evaluation's accuracy. See :mod:`roundoff.eft`.
"""

from __future__ import annotations

import numpy as np

from roundoff import eft
from roundoff.eft import DW
from roundoff.methods._common import output, split
from roundoff.methods._registry import FloatArray, MethodOutput, register
from roundoff.methods.stable import coordinate_scale, length_scale
from roundoff.status import Status, new_status

Vec = tuple[DW, DW, DW]


def _vsub(a: FloatArray, b: FloatArray) -> Vec:
    d = [eft.two_sum(a[k], -b[k]) for k in range(3)]  # exact differences
    return d[0], d[1], d[2]


def _dot(a: Vec, b: Vec) -> DW:
    return eft.add(eft.add(eft.mul(a[0], b[0]), eft.mul(a[1], b[1])), eft.mul(a[2], b[2]))


def _cross(a: Vec, b: Vec) -> Vec:
    return (
        eft.sub(eft.mul(a[1], b[2]), eft.mul(a[2], b[1])),
        eft.sub(eft.mul(a[2], b[0]), eft.mul(a[0], b[2])),
        eft.sub(eft.mul(a[0], b[1]), eft.mul(a[1], b[0])),
    )


def _vscale(a: Vec, k: FloatArray) -> Vec:
    return eft.scale(a[0], k), eft.scale(a[1], k), eft.scale(a[2], k)


def _vdiv(a: Vec, s: DW) -> Vec:
    return eft.div(a[0], s), eft.div(a[1], s), eft.div(a[2], s)


def _where(c: np.ndarray, a: DW, b: DW) -> DW:
    return np.where(c, a[0], b[0]), np.where(c, a[1], b[1])


def _vwhere(c: np.ndarray, a: Vec, b: Vec) -> Vec:
    return _where(c, a[0], b[0]), _where(c, a[1], b[1]), _where(c, a[2], b[2])


@register(
    "compensated",
    "stable in double-word arithmetic of the working precision (TwoSum, Dekker) (ours)",
    faithful=False,
    degree=0,
)
def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches for stations (N, 3, 3) and ranges (N, 3), in their dtype."""
    p1, p2, p3, r = split(stations, ranges)
    s1 = coordinate_scale(p1, p2, p3, r)
    q1, q2, q3, rr = p1 * s1, p2 * s1, p3 * s1, r * s1
    v1 = _vsub(q2, q1)
    v2 = _vsub(q3, q1)
    v3 = _vsub(q3, q2)
    s2 = length_scale(np.stack([c[0] for c in v1]), np.stack([c[0] for c in v2]), rr)
    v1, v2, v3 = _vscale(v1, s2), _vscale(v2, s2), _vscale(v3, s2)
    r1, r2, r3 = (eft.dw(rr[k] * s2) for k in range(3))

    l12, l13, l23 = _dot(v1, v1), _dot(v2, v2), _dot(v3, v3)
    d = eft.sqrt(l12)
    ex = _vdiv(v1, d)
    at2 = (l13[0] >= l12[0]) & (l13[0] >= l23[0])
    at3 = ~at2 & (l12[0] >= l23[0])
    n = _vwhere(at2, _cross(v1, v3), _vwhere(at3, _cross(v2, v3), _cross(v1, v2)))
    nn = eft.sqrt(_dot(n, n))
    ez = _vdiv(n, nn)
    ey = _cross(ez, ex)
    i = _dot(ex, v2)
    j = eft.div(nn, d)
    two_d = eft.scale(d, 2.0)
    x = eft.add(eft.scale(d, 0.5), eft.div(eft.mul(eft.sub(r1, r2), eft.add(r1, r2)), two_d))
    two_x = eft.scale(x, 2.0)
    jj = eft.mul(j, j)
    two_j = eft.scale(j, 2.0)
    y13 = eft.div(
        eft.add(
            eft.add(eft.mul(eft.sub(r1, r3), eft.add(r1, r3)), eft.mul(eft.sub(i, two_x), i)), jj
        ),
        two_j,
    )
    dmi = eft.sub(d, i)
    y23 = eft.div(
        eft.add(
            eft.add(
                eft.mul(eft.sub(r2, r3), eft.add(r2, r3)),
                eft.mul(dmi, eft.sub(eft.sub(two_x, d), i)),
            ),
            jj,
        ),
        two_j,
    )
    y = _where(l23[0] < l13[0], y23, y13)
    # Height from the sphere of the nearest station (see ``stable``).
    use2 = r2[0] < r1[0]
    a = _where(use2, eft.sub(x, d), x)
    rk = _where(use2, r2, r1)
    use3 = r3[0] < rk[0]
    a = _where(use3, eft.sub(x, i), a)
    b = _where(use3, eft.sub(y, j), y)
    rk = _where(use3, r3, rk)
    z2 = eft.sub(eft.mul(eft.sub(rk, a), eft.add(rk, a)), eft.mul(b, b))

    status = new_status(d[0].shape)
    degenerate = ~(d[0] > 0) | ~(nn[0] > 0)
    overflow = ~(np.isfinite(z2[0]) | degenerate)  # inputs are finite by contract
    status[degenerate] |= int(Status.DEGENERATE_STATIONS)
    status[overflow & ~degenerate] |= int(Status.OVERFLOW)
    status[~degenerate & ~overflow & (z2[0] < 0)] |= int(Status.NO_REAL_SOLUTION)
    z = eft.sqrt(z2)
    unscale = 1 / (s1 * s2)
    upper, lower = [], []
    for k in range(3):
        inplane = eft.add(eft.mul(x, ex[k]), eft.mul(y, ey[k]))
        lift = eft.mul(z, ez[k])
        up = eft.add(eft.dw(p1[k]), eft.scale(eft.add(inplane, lift), unscale))
        lo = eft.add(eft.dw(p1[k]), eft.scale(eft.sub(inplane, lift), unscale))
        upper.append(eft.to_single(up))
        lower.append(eft.to_single(lo))
    return output(np.stack(upper), np.stack(lower), status)
