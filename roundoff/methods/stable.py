"""``stable``: an evaluation designed from the harness's findings (not from the paper).

What the measurements showed (reports/README.md):

- writing the foot point in the nearly parallel basis (v1, v2) — as formula (12)
  does, with coefficients B1/D3, B2/D3 that grow like 1/ε on thin station
  triangles — loses up to all digits on caps and needles, far beyond the
  problem's conditioning;
- identity (8)'s square root of a difference loses half the digits as the foot
  point approaches a station line;
- the textbook local frame keeps its stability ratio of order 1 on most
  families, but it overflows or underflows with the data, and on a far apex
  (one station far from a short pair) it takes differences of large computed
  numbers.

So: the local-frame algorithm of :mod:`roundoff.methods._frame` in plain
working-precision arithmetic — a frame along the longest edge with the normal
from the two shorter ones, edges formed from the stations themselves, every
difference of squares as a product, the height from the nearest sphere, and
exact power-of-two scaling applied as integer exponents, so that no
intermediate, nor the unscaling, overflows or underflows for finite inputs
whose solution is representable.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.methods import _frame
from roundoff.methods.registry import register


class _PlainArithmetic:
    """Working-precision arrays with numpy's operators (one rounding per operation)."""

    def lift(self, x: FloatArray) -> FloatArray:
        return x

    def diff(self, x: FloatArray, y: FloatArray) -> FloatArray:
        return x - y

    def add(self, a: FloatArray, b: FloatArray) -> FloatArray:
        return a + b

    def sub(self, a: FloatArray, b: FloatArray) -> FloatArray:
        return a - b

    def mul(self, a: FloatArray, b: FloatArray) -> FloatArray:
        return a * b

    def div(self, a: FloatArray, b: FloatArray) -> FloatArray:
        return a / b

    def sqrt(self, a: FloatArray) -> FloatArray:
        return np.sqrt(a)

    def half(self, a: FloatArray) -> FloatArray:
        return a * 0.5

    def twice(self, a: FloatArray) -> FloatArray:
        return a * 2

    def lead(self, a: FloatArray) -> FloatArray:
        return a

    def where(self, cond: npt.NDArray[np.bool_], a: FloatArray, b: FloatArray) -> FloatArray:
        return np.where(cond, a, b)

    def scale(self, a: FloatArray, f: _frame.Pow2) -> FloatArray:
        return (a * f[0]) * f[1]

    def neg(self, a: FloatArray) -> FloatArray:
        return -a

    def rounded(self, a: FloatArray) -> FloatArray:
        return a


PLAIN = _PlainArithmetic()


@register(
    "stable",
    "frame along the longest edge, products of sums and differences, exact scaling (ours)",
    faithful=False,
    degree=0,
    compiled=True,
)
def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches by the frame algorithm in working precision.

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
    return _frame.solve(PLAIN, stations, ranges)
