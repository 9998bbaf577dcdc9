"""Two operations the kernels need that numba does not offer, as LLVM intrinsics: a
fused multiply-add requested explicitly, and an array view without a reference count.

Imported only by compiled kernels (:mod:`roundoff.methods.compiled`), so ``import
roundoff`` does not import numba.
"""

from __future__ import annotations

from typing import Any

from llvmlite import ir
from numba import types
from numba.extending import intrinsic


def _fma_typing(typingctx, a, b, c):  # type: ignore[no-untyped-def]
    """a·b + c rounded once (IEEE 754's fusedMultiplyAdd), of three floats of one type."""
    if not (isinstance(a, types.Float) and a == b == c):
        return None

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.fma(args[0], args[1], args[2])

    return a(a, b, c), codegen


#: a·b + c with one rounding, explicitly (the kernels forbid LLVM to contract a·b + c
#: on its own). Correctly rounded by definition, so the same bits on every machine: a
#: processor's instruction where it has one (x86-64 since 2013, every 64-bit ARM), the C
#: library's correctly rounded ``fma`` where not.
fma: Any = intrinsic(_fma_typing)


def _borrowed_typing(typingctx, a):  # type: ignore[no-untyped-def]
    """The same array (data, shape, strides) without its reference count."""
    if not isinstance(a, types.Array):
        return None

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        src = context.make_array(a)(context, builder, value=args[0])
        out = context.make_array(a)(context, builder)
        out.meminfo = ir.Constant(out.meminfo.type, None)
        out.parent = ir.Constant(out.parent.type, None)
        for field in ("nitems", "itemsize", "data", "shape", "strides"):
            setattr(out, field, getattr(src, field))
        return out._getvalue()

    return a(a), codegen


#: A view of a kernel's own scratch array that numba does not reference-count.
#:
#: numba counts references to every array it passes to a kernel it does not inline, with
#: an atomic increment and decrement per array and call: in ``compensated_newton``'s
#: iteration, whose helpers take a dozen work arrays each, those atomics were 55% of the
#: run time (perf: ``lock incq``/``lock decq`` in NRT_incref/NRT_decref). A borrowed view
#: has no meminfo, so they are skipped. Its owner must outlive it: borrow only arrays that
#: live for the whole call — a kernel's own arguments, which its caller holds (the
#: compensated_newton kernels take their workspace so) — never one the kernel allocates.
borrowed: Any = intrinsic(_borrowed_typing)
