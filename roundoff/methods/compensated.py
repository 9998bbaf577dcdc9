"""``compensated``: ``stable``'s algorithm in double-word arithmetic of the working precision.

For hardware with float32 and nothing wider: every step of the local-frame
algorithm (:mod:`roundoff.methods._frame`: exact power-of-two scaling, edges
from the stations, the frame, the in-plane coordinates, the height) is
carried as a pair of working-precision numbers with error-free
transformations (TwoSum; TwoProduct by Dekker's splitting, as numpy has no
fused multiply-add), so pure float32 arithmetic gives close to a float64
evaluation's accuracy. The edge vectors are exact (TwoSum of the scaled
coordinates). See :mod:`roundoff.kernels.eft`.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.kernels import eft
from roundoff.kernels.eft import DW
from roundoff.methods import _frame
from roundoff.methods.registry import register


class _DoubleWordArithmetic:
    """Pairs (hi, lo) of working-precision arrays (:mod:`roundoff.kernels.eft`)."""

    def lift(self, x: FloatArray) -> DW:
        return eft.dw(x)

    def diff(self, x: FloatArray, y: FloatArray) -> DW:
        return eft.two_sum(x, -y)  # exact

    def add(self, a: DW, b: DW) -> DW:
        return eft.add(a, b)

    def sub(self, a: DW, b: DW) -> DW:
        return eft.sub(a, b)

    def mul(self, a: DW, b: DW) -> DW:
        return eft.mul(a, b)

    def div(self, a: DW, b: DW) -> DW:
        return eft.div(a, b)

    def sqrt(self, a: DW) -> DW:
        return eft.sqrt(a)

    def half(self, a: DW) -> DW:
        return eft.scale(a, 0.5)

    def twice(self, a: DW) -> DW:
        return eft.scale(a, 2.0)

    def lead(self, a: DW) -> FloatArray:
        return a[0]

    def where(self, cond: npt.NDArray[np.bool_], a: DW, b: DW) -> DW:
        return np.where(cond, a[0], b[0]), np.where(cond, a[1], b[1])

    def scale(self, a: DW, f: _frame.Pow2) -> DW:
        hi = (a[0] * f[0]) * f[1]
        lo = (a[1] * f[0]) * f[1]
        # Scaled into the subnormal range each part would round to the fixed grid on
        # its own (two roundings); round the pair first, then scale (one rounding).
        sub = np.abs(hi) < np.finfo(hi.dtype).tiny
        if sub.any():
            hi = np.where(sub, ((a[0] + a[1]) * f[0]) * f[1], hi)
            lo = np.where(sub, 0, lo)
        return hi, lo

    def neg(self, a: DW) -> DW:
        return eft.neg(a)

    def rounded(self, a: DW) -> FloatArray:
        return eft.to_single(a)


DOUBLE_WORD = _DoubleWordArithmetic()


@register(
    "compensated",
    "stable in double-word arithmetic of the working precision (TwoSum, Dekker) (ours)",
    faithful=False,
    degree=0,
    compiled=True,
)
def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches by the frame algorithm in double-word arithmetic.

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
    return _frame.solve(DOUBLE_WORD, stations, ranges)
