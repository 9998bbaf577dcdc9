"""The registry of evaluations: one object per method, one common signature."""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from roundoff.core.background import COMPILES
from roundoff.core.contract import Evaluate, FloatArray, MethodOutput, positive_nans
from roundoff.core.status import Status


@dataclass(frozen=True)
class Method:
    """A registered evaluation: its name, its function and a one-line summary."""

    name: str
    evaluate: Evaluate
    summary: str
    faithful: bool = True  # one of the paper's evaluations as docs/methods.md defines it
    #: Degree (in lengths) of the evaluation's highest-degree intermediate; cases
    #: whose lengths L have u·L^degree below the dtype's smallest normal number
    #: get the UNDERFLOW status instead of a silently wrong answer.
    degree: int = 6
    #: Too slow for full sweeps: the report measures it on a stated subsample.
    expensive: bool = False
    #: The numpy form of the evaluation: the readable reference the compiled kernel
    #: (``evaluate``) agrees with bit for bit, and what operation counting and tracing
    #: run on. For an evaluation without a kernel, ``evaluate`` itself.
    reference: Evaluate | None = None
    #: Calls LAPACK (through scipy): its last bits follow the machine's BLAS kernels, so
    #: the report's rows for it may differ between machines (docs/reproducibility.md).
    lapack: bool = False

    @property
    def numpy_form(self) -> Evaluate:
        """The numpy form (:attr:`reference`, or ``evaluate`` where there is no kernel)."""
        return self.reference or self.evaluate


_REGISTRY: dict[str, Method] = {}
#: User-supplied evaluations imported by name: looked up like the built-in ones, but never
#: listed by method_names() (a solver named once must not join every later sweep).
_USER: dict[str, Method] = {}

#: Optional per-method functions returning named intermediates (see roundoff.localize.trace).
Tracer = Callable[[FloatArray, FloatArray], dict[str, FloatArray]]
_TRACERS: dict[str, Tracer] = {}


def _invalid(n: int, dtype: Any) -> MethodOutput:
    nan = np.full((n, 3), np.nan, dtype=dtype)
    return MethodOutput(nan, nan.copy(), np.full(n, _INVALID, dtype=np.uint8))


_INVALID = int(Status.INVALID_INPUT)
#: The largest valid flag combination (every flag of roundoff.Status set).
# Three-station flags: AMBIGUOUS_SIDE is for more than three stations only (uint16).
_FLAG_MAX = int(sum(int(s) for s in Status if s != Status.AMBIGUOUS_SIDE))


def _checked_user_output(
    spec: str, func: Callable[..., Any], stations: FloatArray, ranges: FloatArray
) -> MethodOutput:
    """A user solver's answer, validated: a solver that raises, returns the wrong shape or
    dtype, or a status outside the flags, answers INVALID_INPUT for the rows concerned (all
    of them when the whole output is unusable), with a warning naming the solver — never a
    whole-batch failure."""
    import warnings

    n = stations.shape[0]
    dt = stations.dtype
    try:
        upper, lower, status = func(stations, ranges)
        upper, lower = np.asanyarray(upper), np.asanyarray(lower)
        st = np.asarray(status)
    except Exception as exc:  # a user's solver may raise anything
        warnings.warn(f"method {spec!r} raised {type(exc).__name__}: {exc}", stacklevel=3)
        return _invalid(n, dt)
    if upper.shape != (n, 3) or lower.shape != (n, 3) or st.shape != (n,):
        warnings.warn(
            f"method {spec!r} returned shapes {upper.shape}, {lower.shape}, {st.shape}; "
            f"expected ({n}, 3), ({n}, 3), ({n},)",
            stacklevel=3,
        )
        return _invalid(n, dt)
    if upper.dtype != dt or lower.dtype != dt:
        warnings.warn(
            f"method {spec!r} returned {upper.dtype}/{lower.dtype} for {dt} inputs: it does "
            "not compute in the compute dtype",
            stacklevel=3,
        )
        return _invalid(n, dt)
    ok_status = np.issubdtype(st.dtype, np.integer) or st.dtype == np.bool_
    flags = st.astype(np.int64) if ok_status else np.full(n, -1, dtype=np.int64)
    bad = (flags < 0) | (flags > _FLAG_MAX)
    if bad.any():
        warnings.warn(
            f"method {spec!r} returned {int(bad.sum())} statuses outside the flags "
            f"0..{_FLAG_MAX}: those rows are INVALID_INPUT",
            stacklevel=3,
        )
    flags = np.where(bad, _INVALID, flags)
    upper = np.where(bad[:, None], np.nan, upper).astype(dt)
    lower = np.where(bad[:, None], np.nan, lower).astype(dt)
    return MethodOutput(upper, lower, flags.astype(np.uint8))


def register_tracer(name: str) -> Callable[[Tracer], Tracer]:
    """Decorator registering a method's tracer.

    Parameters
    ----------
    name : str
        The method's registered name.

    Returns
    -------
    callable
        The decorator; it registers ``func(stations, ranges) -> {name: (N,) array}``.
    """

    def decorate(func: Tracer) -> Tracer:
        _TRACERS[name] = func
        return func

    return decorate


def tracer(name: str) -> Tracer | None:
    """The method's tracer, if it has one.

    Parameters
    ----------
    name : str

    Returns
    -------
    callable or None
    """
    return _TRACERS.get(name)


def register(
    name: str,
    summary: str,
    *,
    faithful: bool = True,
    degree: int = 6,
    expensive: bool = False,
    compiled: bool = False,
    lapack: bool = False,
) -> Callable[[Evaluate], Evaluate]:
    """Decorator registering an evaluation under a name.

    Parameters
    ----------
    name : str
        Unique name (ValueError if taken).
    summary : str
        One line for ``roundoff methods``.
    faithful : bool
        One of the paper's evaluations as docs/methods.md defines it.
    degree : int
        Degree in lengths of its highest-degree intermediate (see :class:`Method`).
    expensive : bool
        Too slow for full sweeps.
    compiled : bool
        The decorated function is the numpy form, and
        ``roundoff.methods.compiled.<name>.evaluate`` its compiled kernel: the method
        evaluates with the kernel (compiled on first use) and keeps the numpy form as
        its :attr:`Method.reference`.
    lapack : bool
        It calls LAPACK (see :attr:`Method.lapack`).

    Returns
    -------
    callable
        The decorator.
    """

    def decorate(func: Evaluate) -> Evaluate:
        if name in _REGISTRY:
            raise ValueError(f"method {name!r} is already registered")
        evaluate = _compiled(name, func) if compiled else func
        reference = func if compiled else None
        _REGISTRY[name] = Method(
            name, evaluate, summary, faithful, degree, expensive, reference, lapack
        )
        return func

    return decorate


def _compiled(name: str, reference: Evaluate) -> Evaluate:
    """The compiled kernel of ``name``, imported (and numba with it) on first use; until
    the kernel of the batch's dtype is compiled (in the background), its numpy form
    ``reference`` answers: bit for bit the same (tests/test_compiled.py)."""

    def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
        kernel = kernel_for(name, np.asarray(stations).dtype)
        out = (reference if kernel is None else kernel)(stations, ranges)
        positive_nans(out.upper, out.lower)  # the same bytes from either
        return out

    evaluate.__doc__ = f"The compiled kernel of {name!r} (roundoff.methods.compiled.{name})."
    return evaluate


def _prepare(name: str, dtype: str) -> None:
    """Compile (or load from the cache) ``name``'s kernels for ``dtype``: the batch loop
    and, for a block kernel, trilaterate's one pass."""
    kernel = load_kernel(name)
    st = np.array([[[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 4.0, 0.0]]], dtype=dtype)
    rg = np.sqrt(np.array([[17.0, 17.0, 17.0]], dtype=dtype))
    with np.errstate(all="ignore"):
        kernel(st, rg)
        fused = load_fused(_REGISTRY[name])
        if fused is not None:
            fused(st, rg, 1.0)


def kernel_for(name: str, dtype: Any, wait: bool = False) -> Evaluate | None:
    """The compiled kernel of ``name`` if its ``dtype`` form is ready, else None (and its
    compilation started in the background).

    Parameters
    ----------
    name : str
        A registered compiled method.
    dtype : dtype-like
        The compute dtype of the batch.
    wait : bool
        Compile now (in this thread) if needed; never None then.

    Returns
    -------
    callable or None
        None while the kernel compiles: the caller evaluates the numpy form.
    """
    dt = np.dtype(dtype).name
    # Imported here, in the caller's thread: without numba this raises at once.
    kernel = load_kernel(name)
    wait = wait or dt not in ("float32", "float64")
    if not COMPILES.ready((name, dt), functools.partial(_prepare, name, dt), wait):
        return None
    return kernel


def wait_for_kernels(names: Any = None, dtypes: Any = ("float32", "float64")) -> None:
    """Compile (or load) every compiled method's kernels now, in this thread.

    Parameters
    ----------
    names : sequence of str, optional
        Default every registered compiled method.
    dtypes : sequence of dtype-like
    """
    for name, dt in _compiled_pairs(names, dtypes):
        kernel_for(name, dt, wait=True)


def preload_kernels(names: Any = None, dtypes: Any = ("float32", "float64")) -> None:
    """Start loading (or compiling) every compiled method's kernels in background threads
    and return at once; a later :func:`wait_for_kernels` waits for them instead of
    loading them a second time.

    Parameters
    ----------
    names : sequence of str, optional
        Default every registered compiled method.
    dtypes : sequence of dtype-like
    """
    for name, dt in _compiled_pairs(names, dtypes):
        kernel_for(name, dt)


def _compiled_pairs(names: Any, dtypes: Any) -> list[tuple[str, Any]]:
    """(method, dtype) of every compiled method among ``names`` (default all)."""
    chosen = names if names is not None else list(_REGISTRY)
    return [(n, dt) for n in chosen if _REGISTRY[n].reference is not None for dt in dtypes]


def load_kernel(name: str) -> Evaluate:
    """Import a method's compiled kernel.

    Parameters
    ----------
    name : str
        The method; its kernel is ``roundoff.methods.compiled.<name>.evaluate``.

    Returns
    -------
    callable
        The kernel, with the common signature. Without numba (an unsupported
        platform) a RuntimeError says so and how to run the numpy forms instead.
    """
    import importlib

    if name in _KERNELS:
        return _KERNELS[name]
    try:
        module = importlib.import_module(f"roundoff.methods.compiled.{name}")
    except ImportError as exc:
        if "numba" not in str(exc) and "llvmlite" not in str(exc):
            raise
        raise RuntimeError(
            f"method {name!r} runs as a numba-compiled kernel, and numba cannot be imported "
            f"here ({exc}); install numba (pip install numba), or evaluate the numpy form "
            f"get_method({name!r}).reference directly"
        ) from exc
    _KERNELS[name] = module.evaluate
    return module.evaluate


_KERNELS: dict[str, Evaluate] = {}


def load_fused(method: Method) -> Callable[..., Any] | None:
    """A registered method's one-pass form of ``trilaterate``, where it has one.

    Parameters
    ----------
    method : Method
        A method as :func:`get_method` returns it.

    Returns
    -------
    callable or None
        ``solve(stations, ranges, decisive) -> (MethodOutput, slow)``
        (:func:`roundoff.methods.compiled._shared.run_fused`): for a registered method
        whose compiled module has a ``fused`` driver (a block kernel), else None —
        also where numba cannot be imported (the general path then says so).
    """
    import importlib

    if method.reference is None or _REGISTRY.get(method.name) is not method:
        return None
    try:
        # By name, as load_kernel: the compiled modules import the numpy forms, which
        # import this registry.
        module = importlib.import_module(f"roundoff.methods.compiled.{method.name}")
        shared = importlib.import_module("roundoff.methods.compiled._shared")
    except ImportError:
        return None
    driver = getattr(module, "fused", None)
    if driver is None:
        return None
    return functools.partial(shared.run_fused, driver)


def method_names(*, expensive: bool = True) -> list[str]:
    """Names of the registered evaluations, in registration order.

    Parameters
    ----------
    expensive : bool
        False leaves out those too slow for full sweeps.

    Returns
    -------
    list of str
    """
    return [n for n, m in _REGISTRY.items() if expensive or not m.expensive]


def get_method(method: str | Method) -> Method:
    """Look a method up by name.

    A name ``"package.module:function"`` imports a user-supplied evaluation with
    the common signature and registers it under that name (see
    :func:`register_callable`).

    Parameters
    ----------
    method : str or Method
        A name, or a :class:`Method` (passes through).

    Returns
    -------
    Method
        ValueError for an unknown name, TypeError for anything else.
    """
    if isinstance(method, Method):
        return method
    if not isinstance(method, str):
        raise TypeError(f"method must be a name or a Method, got {type(method).__name__}")
    if method not in _REGISTRY and ":" in method:
        return _USER[method] if method in _USER else register_callable(method)
    try:
        return _REGISTRY[method]
    except KeyError:
        raise ValueError(
            f"unknown method {method!r}; registered: {', '.join(_REGISTRY)} "
            "(or give package.module:function)"
        ) from None


def register_callable(spec: str) -> Method:
    """Import ``package.module:function`` and register it as an evaluation.

    The function takes stations (N, 3, 3) and ranges (N, 3) in the compute dtype
    and returns (upper, lower, status): (N, 3), (N, 3) in that dtype and (N,)
    integer flags of :class:`roundoff.Status` (0 where it has an answer). The
    current directory is importable. An attribute ``degree`` on the function
    enables the UNDERFLOW check (see :class:`Method`). Its output is validated
    per call: a solver that raises or answers malformed rows gets INVALID_INPUT
    there, with a warning.

    Parameters
    ----------
    spec : str
        ``package.module:function``; also the registered name.

    Returns
    -------
    Method
    """
    import importlib
    import os
    import sys

    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ValueError(f"method {spec!r}: expected package.module:function")
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    try:
        func = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"method {spec!r}: cannot import it ({exc})") from exc
    if not callable(func):
        raise TypeError(f"method {spec!r} is not callable")

    def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
        return _checked_user_output(spec, func, stations, ranges)

    m = Method(spec, evaluate, f"user-supplied {spec}", False, int(getattr(func, "degree", 0)))
    _USER[spec] = m
    return m
