"""The registry of evaluations: one object per method, one common signature."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.floating[Any]]


class MethodOutput(NamedTuple):
    """What an evaluation returns for N cases, all in the compute dtype.

    upper, lower: (N, 3) arrays (DESIGN §3 branch order); status: (N,) uint8
    flags of :class:`roundoff.Status` that the evaluation itself decided
    (NO_REAL_SOLUTION, DEGENERATE_STATIONS, OVERFLOW).
    """

    upper: FloatArray
    lower: FloatArray
    status: npt.NDArray[np.uint8]


#: The common signature: stations (N, 3, 3) and ranges (N, 3), both already in
#: the compute dtype, finite, ranges non-negative.
Evaluate = Callable[[FloatArray, FloatArray], MethodOutput]


@dataclass(frozen=True)
class Method:
    """A registered evaluation: its name, its function and a one-line summary."""

    name: str
    evaluate: Evaluate
    summary: str
    faithful: bool = True  # one of the paper's evaluations as DESIGN §4 defines it
    #: Degree (in lengths) of the evaluation's highest-degree intermediate; cases
    #: whose lengths L have u·L^degree below the dtype's smallest normal number
    #: get the UNDERFLOW status instead of a silently wrong answer.
    degree: int = 6


_REGISTRY: dict[str, Method] = {}


def register(
    name: str, summary: str, *, faithful: bool = True, degree: int = 6
) -> Callable[[Evaluate], Evaluate]:
    """Decorator registering an evaluation under ``name`` (``degree``: see :class:`Method`)."""

    def decorate(func: Evaluate) -> Evaluate:
        if name in _REGISTRY:
            raise ValueError(f"method {name!r} is already registered")
        _REGISTRY[name] = Method(name, func, summary, faithful, degree)
        return func

    return decorate


def method_names() -> list[str]:
    """Names of every registered evaluation, in registration order."""
    return list(_REGISTRY)


def get_method(method: str | Method) -> Method:
    """Look a method up by name (a :class:`Method` passes through)."""
    if isinstance(method, Method):
        return method
    if not isinstance(method, str):
        raise TypeError(f"method must be a name or a Method, got {type(method).__name__}")
    try:
        return _REGISTRY[method]
    except KeyError:
        raise ValueError(f"unknown method {method!r}; registered: {', '.join(_REGISTRY)}") from None
