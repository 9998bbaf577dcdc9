"""Elementwise math that gives the same bits on every machine.

Case generation, the exact truth and the metrics must produce the same numbers on
any x86-64 or ARM machine, with any BLAS and any SIMD level (docs/reproducibility.md).
numpy does not promise that
for its transcendental ufuncs (``sin``, ``log2``, ``power``, … dispatch to
SIMD-specific implementations), for anything that goes through BLAS or LAPACK
(``linalg``, ``dot``, ``matmul``, ``einsum``'s summation kernels), nor for
``Generator.normal`` (the ziggurat's tails call the C library's ``exp``/``log``,
which differ between FMA and non-FMA builds).

Everything here is built only from operations IEEE 754 rounds correctly and numpy
evaluates one at a time — ``+ - * /``, ``sqrt``, comparisons, ``rint``, ``frexp``,
``ldexp`` — in a fixed order, so the result is a function of the inputs alone. The
functions are accurate to a few ulps, which is all the generators and the reports
need; what matters is that they are *reproducible*, not correctly rounded.

Random draws use only ``Generator.random`` (an exact multiple of 2⁻⁵³) and
``Generator.integers``, both bit-exact functions of the seed.
"""

from roundoff.core.portable.elementary import (
    TRIG_LIMIT,
    cos,
    exp2,
    exp_in,
    log,
    log2,
    log_in,
    log_spaced,
    power,
    sin,
    sin_cos,
)
from roundoff.core.portable.linear import (
    det,
    dot,
    lstsq,
    matvec,
    norm,
    singular_values,
    solve,
    symmetric_eigen,
    total,
)
from roundoff.core.portable.random import (
    QUATERNION_RANGE,
    normal,
    rotations,
    uniform,
    unit_vectors,
)

__all__ = [
    "QUATERNION_RANGE",
    "TRIG_LIMIT",
    "cos",
    "det",
    "dot",
    "exp2",
    "exp_in",
    "log",
    "log2",
    "log_in",
    "log_spaced",
    "lstsq",
    "matvec",
    "norm",
    "normal",
    "power",
    "rotations",
    "sin",
    "sin_cos",
    "singular_values",
    "solve",
    "symmetric_eigen",
    "total",
    "uniform",
    "unit_vectors",
]
