"""``stable``: an evaluation designed from the harness's findings (not from the paper).

What the measurements showed (reports/README.md):

- writing the foot point in the nearly parallel basis (v1, v2) — as formula (12)
  does, with coefficients B1/D3, B2/D3 that grow like 1/ε on thin station
  triangles — loses up to all digits on caps and needles, far beyond the
  problem's conditioning;
- identity (8)'s square root of a difference loses half the digits as the foot
  point approaches a station line;
- the textbook local frame was the one evaluation whose stability ratio stayed
  of order 1 at p99 on every family (with a heavy tail near the base plane), but
  it overflows or underflows with the data.

So: an orthonormal frame whose normal is v1 × v2 from the coordinates (no
Gram–Schmidt on a nearly parallel v2), in-plane coordinates from the frame,
differences of squares as products of sums and differences, and exact
power-of-two scaling of all lengths to [1, 2) — so that no intermediate
overflows or underflows for finite inputs whose solution is representable.
Every operation runs in the working precision.
"""

from __future__ import annotations

import numpy as np

from roundoff.methods._common import cross, dot, output, split
from roundoff.methods._registry import FloatArray, MethodOutput, register
from roundoff.status import Status, new_status


def _pow2_scale(m: FloatArray) -> FloatArray:
    """2^-e with m · 2^-e in [0.5, 1) (1 where m is 0 or not finite): exact scaling."""
    _, e = np.frexp(np.where((m > 0) & np.isfinite(m), m, 1))
    return np.ldexp(np.ones_like(m), -e)


def coordinate_scale(p1: FloatArray, p2: FloatArray, p3: FloatArray, r: FloatArray) -> FloatArray:
    """Stage 1 (exact): 2^-e bringing every coordinate and range below 1, so that
    differences of coordinates cannot overflow. Arguments (3, N); result (N,)."""
    # Reductions over the leading axis of component-major arrays run along memory.
    big = np.abs(np.stack([p1, p2, p3])).reshape(9, -1).max(axis=0)
    return _pow2_scale(np.maximum(big, r.max(axis=0)))


def length_scale(v1: FloatArray, v2: FloatArray, r: FloatArray) -> FloatArray:
    """Stage 2 (exact): 2^-e bringing the configuration's lengths to about 1."""
    return _pow2_scale(np.maximum(np.abs(np.concatenate([v1, v2])).max(axis=0), r.max(axis=0)))


@register(
    "stable",
    "orthonormal frame from v1 × v2, products of sums and differences, power-of-two scaling (ours)",
    faithful=False,
    degree=0,
)
def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches for stations (N, 3, 3) and ranges (N, 3), in their dtype."""
    p1, p2, p3, r = split(stations, ranges)
    s1 = coordinate_scale(p1, p2, p3, r)
    v1 = (p2 * s1) - (p1 * s1)
    v2 = (p3 * s1) - (p1 * s1)
    rr = r * s1
    s2 = length_scale(v1, v2, rr)
    v1 = v1 * s2
    v2 = v2 * s2
    rr = rr * s2
    r1, r2, r3 = rr[0], rr[1], rr[2]

    d = np.sqrt(dot(v1, v1))
    ex = v1 / d
    # n = v1 × v2 = e12 × e23 = e13 × e23: take it at the vertex opposite the longest
    # edge, whose angle has the largest sine, so that the cross product does not
    # cancel on needles (where the angle at p1 may be tiny).
    v3 = v2 - v1
    l12, l13, l23 = dot(v1, v1), dot(v2, v2), dot(v3, v3)
    at2 = (l13 >= l12) & (l13 >= l23)  # longest edge p1 p3: vertex p2
    at3 = ~at2 & (l12 >= l23)  # longest edge p1 p2: vertex p3
    n = np.where(at2, cross(v1, v3), np.where(at3, cross(v2, v3), cross(v1, v2)))
    nn = np.sqrt(dot(n, n))
    ez = n / nn
    ey = cross(ez, ex)
    i = dot(ex, v2)
    j = nn / d  # = ey · v2, from the cross product: accurate for thin triangles
    # x = (r1² - r2² + d²) / 2d and y from the third sphere, with each difference of
    # squares evaluated as a product of a difference and a sum.
    x = d * 0.5 + (r1 - r2) * (r1 + r2) / (d * 2)
    # y from the spheres of p3 and the nearer of p1, p2: on a needle (p3 near p2) the
    # p1–p3 form cancels terms of size L², the p2–p3 form has only terms of size L ε.
    y13 = ((r1 - r3) * (r1 + r3) + (i - x * 2) * i + j * j) / (j * 2)
    y23 = ((r2 - r3) * (r2 + r3) + (d - i) * (x * 2 - d - i) + j * j) / (j * 2)
    y = np.where(l23 < l13, y23, y13)
    # z² from the sphere of the nearest station: the cancellation in r² - |q - p|²
    # is then the smallest (its rounding error scales with r²).
    a = np.where(r2 < r1, x - d, x)
    b = np.where(r2 < r1, y, y)
    rk = np.minimum(r1, r2)
    use3 = r3 < rk
    a = np.where(use3, x - i, a)
    b = np.where(use3, y - j, b)
    rk = np.where(use3, r3, rk)
    z2 = (rk - a) * (rk + a) - b * b

    status = new_status(d.shape)
    degenerate = ~(d > 0) | ~(nn > 0)
    overflow = ~(np.isfinite(z2) | degenerate)  # inputs are finite by contract
    status[degenerate] |= int(Status.DEGENERATE_STATIONS)
    status[overflow & ~degenerate] |= int(Status.OVERFLOW)
    status[~degenerate & ~overflow & (z2 < 0)] |= int(Status.NO_REAL_SOLUTION)
    z = np.sqrt(np.maximum(z2, 0))
    unscale = 1 / (s1 * s2)  # exact: a power of two
    base = p1 + (x * ex + y * ey) * unscale
    lift = (z * ez) * unscale
    return output(base + lift, base - lift, status)
