"""The compiled kernels' machinery: numba's ``njit`` under numpy's IEEE rules.

Imported only by the compiled evaluations (:mod:`roundoff.methods.compiled`) on
their first use, so ``import roundoff`` does not import numba. Every kernel is
cached on disk once per machine and dtype, every file verified before it is loaded
(:mod:`roundoff.kernels.cache`), and compiled with ``error_model="numpy"``
(x / 0 is ±inf or NaN as in numpy, never an exception) and without ``fastmath``:
no reassociation, no reciprocal division and no contraction of a·b + c into a
fused multiply-add, so a kernel rounds exactly where its numpy form does.

A Python float literal is a float64 in numba and would widen a float32
computation: every constant goes through :func:`like`, which gives it the float
type of a value of the kernel's own dtype.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic, overload

from roundoff.kernels import cache as kernel_cache


def _kernel_sources_digest(root: Path | None = None) -> str:
    """A digest of every source file compiled code depends on (the kernels, the compiled
    evaluations, the status values they embed) in the package folder ``root``."""
    root = Path(__file__).resolve().parents[1] if root is None else root
    files = [
        *sorted((root / "kernels").glob("*.py")),
        *sorted((root / "methods" / "compiled").glob("*.py")),
        root / "core" / "status.py",
    ]
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _versioned_cache_dir() -> str:
    """The on-disk cache of the kernels, one folder per version of their sources.

    numba checks a cached kernel against its own source file only, not against the
    files of the kernels it calls (an arithmetic, a shared helper): after an edit of
    one of those it would load stale machine code. Keyed by a digest of all of them,
    any edit compiles afresh. Under NUMBA_CACHE_DIR if set, else the user's cache
    folder (XDG_CACHE_HOME or ~/.cache)."""
    base = numba.config.CACHE_DIR or os.path.join(  # type: ignore[attr-defined]
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "roundoff",
    )
    return os.path.join(base, f"kernels-{_kernel_sources_digest()}")


#: The cache folder of this version of the kernels.
CACHE_DIR = _versioned_cache_dir()
#: Why it cannot be written (None when it can): kernels then compile in each process.
CACHE_UNWRITABLE = kernel_cache.configure(CACHE_DIR, os.path.basename(CACHE_DIR))
_CACHE_READABLE = os.path.isdir(CACHE_DIR) and os.access(CACHE_DIR, os.R_OK | os.X_OK)
if CACHE_UNWRITABLE is not None:
    warnings.warn(
        f"roundoff: the kernel cache {CACHE_DIR} cannot be written ({CACHE_UNWRITABLE}); "
        + (
            "cached kernels are read from it, new ones compiled in each process"
            if _CACHE_READABLE
            else "kernels are compiled in each process without a cache"
        )
        + " (set NUMBA_CACHE_DIR to a writable folder to keep them)",
        kernel_cache.KernelCacheWarning,
        stacklevel=2,
    )

#: The compiler options of every kernel (cached through :mod:`roundoff.kernels.cache`,
#: verified, not through numba's own cache).
OPTIONS: dict[str, Any] = {"error_model": "numpy", "fastmath": False, "nogil": True}


def _cached(dispatcher: Any) -> Any:
    return kernel_cache.attach(
        _typed_by_kind(dispatcher), CACHE_UNWRITABLE is None, _CACHE_READABLE
    )


def _typed_by_kind(dispatcher: Any) -> Any:
    """A kernel called from another one is compiled for its arguments' types, not their
    values: numba types a constant argument as a literal (``row(9, c)`` as
    ``Literal[int](9)``) and compiles, caches and wraps one specialization per constant
    (19 of ``row``, 24 of kahan's ``_consider``). The callee is inlined into its caller,
    where LLVM folds the constants all the same; only the compiling is saved."""
    template = dispatcher.get_call_template
    unliteral: Callable[[Any], Any] = types.unliteral

    def get_call_template(args: Any, kws: Any) -> Any:
        return template(
            tuple(unliteral(a) for a in args), {k: unliteral(v) for k, v in kws.items()}
        )

    dispatcher.get_call_template = get_call_template
    return dispatcher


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
    return _cached(numba.njit(**OPTIONS)(fn))


def inline_kernel(fn: Callable[..., Any]) -> Any:
    """A kernel LLVM always inlines into its callers (numba's ``forceinline``: the
    ``alwaysinline`` attribute).

    For the double-word operations: each is too large for LLVM's inliner to copy into
    its many call sites on its own, and a call left in a loop keeps the loop from
    running several cases at once in vector registers. Inlined by LLVM rather than in
    numba's IR (``inline="always"``), each is typed and compiled once per signature, not
    once per call site: the same machine code speed (measured on every method) for 30%
    less compile time (122 s → 86 s for all kernels on one core). Only kernels call
    them, so they get no CPython wrapper (certified + kahan compile 34.0 → 32.1 s).

    Parameters
    ----------
    fn : callable
        Scalar code over float32 or float64 values.

    Returns
    -------
    numba dispatcher
    """
    options: dict[str, Any] = {**OPTIONS, "forceinline": True, "no_cpython_wrapper": True}
    return _cached(numba.njit(**options)(fn))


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


def _per_float_type(rule: Callable[[type], Any], name: str, doc: str) -> Callable[[Any], Any]:
    """A function of a float x giving ``rule(type of x)``: in Python, and in a kernel as
    a compile-time constant of x's type (one rule for both, so no constant is written twice)."""

    def fn(x: Any) -> Any:
        return rule(type(x))

    @overload(fn, inline="always")
    def _typed(x):  # type: ignore[no-untyped-def]  # numba compares signatures
        if isinstance(x, types.Float):
            value = rule(np.float32 if x.bitwidth == 32 else np.float64)
            return lambda x: value
        return None

    fn.__name__ = fn.__qualname__ = name
    fn.__doc__ = doc
    return fn


_ONE_ARG = """

    Parameters
    ----------
    x : float32 or float64 scalar

    Returns
    -------
    {returns}
    """

#: The smallest normal number of x's float type, typed like x.
tiny = _per_float_type(
    lambda t: t(np.finfo(t).tiny),
    "tiny",
    "The smallest normal number of ``x``'s float type."
    + _ONE_ARG.format(returns="float32 or float64\n        ``np.finfo(type(x)).tiny``."),
)
#: The significand bits of x's float type: 24 or 53.
significand_bits = _per_float_type(
    lambda t: int(np.finfo(t).nmant) + 1,
    "significand_bits",
    "The significand bits of ``x``'s float type."
    + _ONE_ARG.format(returns="int\n        24 or 53 (a compile-time constant in a kernel)."),
)
#: Veltkamp's splitting constant 2^ceil(p/2) + 1: 4097 (float32), 134217729 (float64).
splitter = _per_float_type(
    lambda t: t(2 ** ((np.finfo(t).nmant + 2) // 2) + 1),
    "splitter",
    "Veltkamp's splitting constant 2^ceil(p/2) + 1 of ``x``'s float type."
    + _ONE_ARG.format(returns="float32 or float64\n        4097 or 134217729, typed like ``x``."),
)
#: The smallest subnormal number of x's float type: 2^-149 or 2^-1074.
smallest_subnormal = _per_float_type(
    lambda t: t(np.finfo(t).smallest_subnormal),
    "smallest_subnormal",
    "The smallest positive subnormal number of ``x``'s float type."
    + _ONE_ARG.format(returns="float32 or float64\n        2^-149 or 2^-1074, typed like ``x``."),
)
#: The largest finite number of x's float type.
largest = _per_float_type(
    lambda t: t(np.finfo(t).max),
    "largest",
    "The largest finite number of ``x``'s float type."
    + _ONE_ARG.format(returns="float32 or float64\n        ``np.finfo(type(x)).max``."),
)
#: The unit roundoff u of x's float type: 2^-24 or 2^-53.
half_eps = _per_float_type(
    lambda t: t(np.finfo(t).eps / 2),
    "half_eps",
    "The unit roundoff u of ``x``'s float type."
    + _ONE_ARG.format(returns="float32 or float64\n        2^-24 or 2^-53, typed like ``x``."),
)


@kernel
def np_maximum(a: Any, b: Any) -> Any:
    """``np.maximum`` of two scalars exactly: NaN propagates, a tie keeps ``a``.

    Parameters
    ----------
    a, b : float32 or float64 scalars

    Returns
    -------
    float32 or float64
    """
    return a if (a >= b or a != a) else b


@kernel
def np_minimum(a: Any, b: Any) -> Any:
    """``np.minimum`` of two scalars exactly: NaN propagates, a tie keeps ``a``.

    Parameters
    ----------
    a, b : float32 or float64 scalars

    Returns
    -------
    float32 or float64
    """
    return a if (a <= b or a != a) else b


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
    return np_maximum(a, like(a, 0.0))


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


def writable(a: Any) -> Any:
    """An array as C-contiguous and writable, copied only when it is not one.

    Every kernel call then has one signature per dtype: each kernel is compiled (and
    cached) once per dtype, not again for read-only or strided inputs.

    Parameters
    ----------
    a : array-like

    Returns
    -------
    ndarray
    """
    a = np.asarray(a)
    if a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, order="C", copy=True)


#: 2^(p + 1), p the significand bits: lifts every positive subnormal of x's type into the
#: normal range (2^-1074 · 2^54 = 2^-1020, 2^-149 · 2^25 = 2^-124) exactly.
subnormal_lift = _per_float_type(
    lambda t: t(2.0 ** (np.finfo(t).nmant + 2)),
    "subnormal_lift",
    "2^(p+1) in ``x``'s float type (p its significand bits), exact."
    + _ONE_ARG.format(returns="float32 or float64\n        2^25 or 2^54, typed like ``x``."),
)


@kernel
def frexp_exponent(m: Any) -> int:
    """The exponent e of ``math.frexp(m)`` (m = f 2^e, f in [0.5, 1)) for finite m > 0.

    Branch-free (selects only, no call), so that a loop calling it can be vectorized;
    for m that is 0 or not finite the value is meaningless, and callers select it away.

    Parameters
    ----------
    m : float32 or float64 scalar
        Finite and positive.

    Returns
    -------
    int
        e, read from the bit pattern (of m · 2^(p+1), exactly, where m is subnormal).
    """
    small = m < tiny(m)
    b = _bits(m * subnormal_lift(m) if small else m)
    shift = significand_bits(m) + 1 if small else 0
    if significand_bits(m) == 24:  # float32: 8 exponent bits, bias 127 (a constant test)
        return int((b >> 23) & 0xFF) - 126 - shift
    return int((b >> 52) & 0x7FF) - 1022 - shift


@kernel
def exp2i(k: int, x: Any) -> Any:
    """2^k in ``x``'s float type, exactly as ``np.ldexp(1, k)`` in that type.

    Branch-free: built from the bit pattern for every k (normal, subnormal, 0 below the
    subnormal range, inf above the normal one).

    Parameters
    ----------
    k : int
    x : float32 or float64 scalar
        Gives the type.

    Returns
    -------
    float32 or float64
    """
    one = np.int64(1)
    if significand_bits(x) == 24:
        emin, emax, width, sub = -126, 127, 23, 149
    else:
        emin, emax, width, sub = -1022, 1023, 52, 1074
    kk = np.int64(min(max(k, emin - width - 2), emax + 1))
    normal = (kk - emin + 1) << width
    # 2^k below the normal range is the subnormal with one bit set; 2^(emin - width - 1)
    # is a tie between 0 and the smallest subnormal and rounds to even: 0.
    subnormal = one << min(max(int(kk) + sub, 0), 62)
    infinite = np.int64(2 * emax + 1) << width
    bits = (
        infinite
        if kk > emax
        else (normal if kk >= emin else (subnormal if kk >= emin - width else np.int64(0)))
    )
    return _from_bits(bits, x)
