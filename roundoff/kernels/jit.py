"""The compiled kernels' machinery: numba's ``njit`` under numpy's IEEE rules.

Imported only by the compiled evaluations (:mod:`roundoff.methods.compiled`) on
their first use, so ``import roundoff`` does not import numba. Every kernel is
compiled with ``cache=True`` (once per machine and dtype), ``error_model="numpy"``
(x / 0 is ±inf or NaN as in numpy, never an exception) and without ``fastmath``:
no reassociation, no reciprocal division and no contraction of a·b + c into a
fused multiply-add, so a kernel rounds exactly where its numpy form does.

A Python float literal is a float64 in numba and would widen a float32
computation: every constant goes through :func:`like`, which gives it the float
type of a value of the kernel's own dtype.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic, overload

#: The compiler options of every kernel.
OPTIONS: dict[str, Any] = {"cache": True, "error_model": "numpy", "fastmath": False, "nogil": True}


def kernel(fn: Callable[..., Any]) -> Any:
    """Compile a function as a kernel (lazily, per argument types, cached on disk).

    Parameters
    ----------
    fn : callable
        Scalar code over float32 or float64 values and arrays.

    Returns
    -------
    numba dispatcher
        Callable from Python and from other kernels.
    """
    return numba.njit(**OPTIONS)(fn)


def like(x: Any, value: float) -> Any:
    """``value`` in the float type of ``x`` (in Python: ``type(x)(value)``).

    Parameters
    ----------
    x : float32 or float64 scalar
        A value of the kernel's dtype.
    value : float
        A constant (exactly representable in float32 where the kernel needs it so).

    Returns
    -------
    float32 or float64
        The constant, typed like ``x``.
    """
    return type(x)(value)


@overload(like, inline="always")
def _like(x, value):  # type: ignore[no-untyped-def]  # numba compares signatures
    if isinstance(x, types.Float):
        if x.bitwidth == 32:
            return lambda x, value: np.float32(value)
        return lambda x, value: np.float64(value)
    return None


def tiny(x: Any) -> Any:
    """The smallest normal number of ``x``'s float type.

    Parameters
    ----------
    x : float32 or float64 scalar

    Returns
    -------
    float32 or float64
        ``np.finfo(type(x)).tiny``, typed like ``x``.
    """
    return type(x)(np.finfo(type(x)).tiny)


@overload(tiny, inline="always")
def _tiny(x):  # type: ignore[no-untyped-def]  # numba compares signatures
    if isinstance(x, types.Float):
        if x.bitwidth == 32:
            t32 = np.float32(np.finfo(np.float32).tiny)
            return lambda x: t32
        t64 = np.float64(np.finfo(np.float64).tiny)
        return lambda x: t64
    return None


def significand_bits(x: Any) -> int:
    """The significand bits of ``x``'s float type.

    Parameters
    ----------
    x : float32 or float64 scalar

    Returns
    -------
    int
        24 or 53 (a compile-time constant in a kernel).
    """
    return int(np.finfo(type(x)).nmant) + 1


@overload(significand_bits, inline="always")
def _significand_bits(x):  # type: ignore[no-untyped-def]  # numba compares signatures
    if isinstance(x, types.Float):
        bits = 24 if x.bitwidth == 32 else 53
        return lambda x: bits
    return None


def splitter(x: Any) -> Any:
    """Veltkamp's splitting constant 2^ceil(p/2) + 1 of ``x``'s float type.

    Parameters
    ----------
    x : float32 or float64 scalar

    Returns
    -------
    float32 or float64
        4097 for float32, 134217729 for float64, typed like ``x``.
    """
    return type(x)(2 ** ((np.finfo(type(x)).nmant + 2) // 2) + 1)


@overload(splitter, inline="always")
def _splitter(x):  # type: ignore[no-untyped-def]  # numba compares signatures
    if isinstance(x, types.Float):
        if x.bitwidth == 32:
            return lambda x: np.float32(4097.0)
        return lambda x: np.float64(134217729.0)
    return None


def half_eps(x: Any) -> Any:
    """The unit roundoff u of ``x``'s float type.

    Parameters
    ----------
    x : float32 or float64 scalar

    Returns
    -------
    float32 or float64
        2^-24 or 2^-53, typed like ``x``.
    """
    return type(x)(np.finfo(type(x)).eps / 2)


@overload(half_eps, inline="always")
def _half_eps(x):  # type: ignore[no-untyped-def]  # numba compares signatures
    if isinstance(x, types.Float):
        if x.bitwidth == 32:
            return lambda x: np.float32(2.0**-24)
        return lambda x: np.float64(2.0**-53)
    return None


@kernel
def nonneg_max(a: Any) -> Any:
    """``np.maximum(a, 0)`` exactly: NaN stays NaN, and -0.0 stays -0.0.

    Parameters
    ----------
    a : float32 or float64 scalar

    Returns
    -------
    float32 or float64
        a where a ≥ 0 or a is NaN, else +0 (typed like ``a``).
    """
    zero = like(a, 0.0)
    return a if (a >= zero or a != a) else zero


def _bits_typing(typingctx, x):  # type: ignore[no-untyped-def]
    """The IEEE bit pattern of a float as a signed integer of its width."""
    if x == types.float32:
        sig, width = types.int32(x), 32
    elif x == types.float64:
        sig, width = types.int64(x), 64
    else:
        return None

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.bitcast(args[0], ir.IntType(width))

    return sig, codegen


def _from_bits_typing(typingctx, bits, x):  # type: ignore[no-untyped-def]
    """The float of ``x``'s type whose bit pattern is ``bits``."""
    if x == types.float32:
        sig, kind = types.float32(bits, x), ir.FloatType()
    elif x == types.float64:
        sig, kind = types.float64(bits, x), ir.DoubleType()
    else:
        return None
    width = x.bitwidth

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        value = builder.trunc(args[0], ir.IntType(width)) if width < 64 else args[0]
        return builder.bitcast(value, kind)

    return sig, codegen


# Typed as Any: numba's intrinsic wrappers take the typing context mypy cannot see.
_bits: Any = intrinsic(_bits_typing)
_from_bits: Any = intrinsic(_from_bits_typing)


@kernel
def frexp_exponent(m: Any) -> int:
    """The exponent e of ``math.frexp(m)`` (m = f 2^e, f in [0.5, 1)) for finite m > 0.

    Parameters
    ----------
    m : float32 or float64 scalar
        Finite and positive.

    Returns
    -------
    int
        e, read from the bit pattern for normal m (subnormal m through math.frexp).
    """
    if m < tiny(m):
        return math.frexp(float(m))[1]
    b = _bits(m)
    if significand_bits(m) == 24:  # float32: 8 exponent bits, bias 127
        return int((b >> 23) & 0xFF) - 126
    return int((b >> 52) & 0x7FF) - 1022


@kernel
def exp2i(k: int, x: Any) -> Any:
    """2^k in ``x``'s float type, exactly as ``np.ldexp(1, k)`` in that type.

    Parameters
    ----------
    k : int
    x : float32 or float64 scalar
        Gives the type.

    Returns
    -------
    float32 or float64
        From the bit pattern where 2^k is normal; through math.ldexp otherwise.
    """
    if significand_bits(x) == 24:
        if -126 <= k <= 127:
            return _from_bits(np.int64(k + 127) << 23, x)
        return like(x, math.ldexp(1.0, k))
    if -1022 <= k <= 1023:
        return _from_bits(np.int64(k + 1023) << 52, x)
    return like(x, math.ldexp(1.0, k))
