"""The registry of multi-station solvers: one object per solver, one common signature."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from roundoff.core.contract import FloatArray


class MultiOutput(NamedTuple):
    """What a solver returns for N cases, in the compute dtype.

    upper, lower: (N, 3) (equal unless the solver reports two mirror minimizers);
    status: (N,) flags (uint8 from a solver, uint16 once the side test may add
    AMBIGUOUS_SIDE); triple: (N, 3) station indices the answer was computed from
    (``best_triple``), or None.
    """

    upper: FloatArray
    lower: FloatArray
    status: npt.NDArray[np.unsignedinteger[Any]]
    triple: npt.NDArray[np.int64] | None = None


#: The common signature: stations (N, n, 3), ranges (N, n) in the compute dtype (finite,
#: ranges non-negative) and the objective to minimize; a ``weighted`` solver also takes
#: ``weights=`` (N, n), wᵢ ∝ 1/σᵢ² in (0, 1] (:func:`roundoff.core.inputs.station_weights`).
Solve = Callable[..., MultiOutput]


@dataclass(frozen=True)
class MultiMethod:
    """A registered solver for n ≥ 3 stations."""

    name: str
    solve: Solve
    summary: str
    #: The objectives it can minimize (roundoff.truth.multistation.OBJECTIVES, or
    #: "triple": the exact solution of the three stations it picked); the first is its
    #: default, and what its accuracy is measured against.
    objectives: tuple[str, ...]
    #: Compute dtypes it really computes in (scipy works in float64 internally).
    compute_dtypes: tuple[str, ...] = ("float32", "float64")
    #: Runs one case at a time in Python: the report measures it on a subsample.
    per_row: bool = False
    #: Iterates to convergence (the recommendation's cost class 1; closed forms are 0).
    iterative: bool = False
    #: Calls LAPACK (SVD, eigenvalues, scipy): its last bits follow the machine's BLAS
    #: kernels, so the report's rows for it may differ between machines.
    lapack: bool = False
    #: The side search's minimization for this solver's answers ((stations, the same
    #: centred, ranges, starts, max_iter) → (points, converged),
    #: :data:`roundoff.multi.side.Refine`); None: compensated_newton's compiled iteration.
    side_refine: Callable[[FloatArray, FloatArray, FloatArray, FloatArray, int], Any] | None = None
    #: Minimizes Σwᵢρᵢ² with per-station weights (``solve(..., weights=)``); the others
    #: refuse a batch whose σ differ between stations.
    weighted: bool = False

    @property
    def cost_class(self) -> int:
        """0 closed form, 1 iterative (vectorised), 2 one case at a time in Python."""
        return 2 if self.per_row else 1 if self.iterative else 0


_REGISTRY: dict[str, MultiMethod] = {}


def register(method: MultiMethod) -> MultiMethod:
    """Add a solver under its name.

    Parameters
    ----------
    method : MultiMethod

    Returns
    -------
    MultiMethod
        The same object.
    """
    if method.name in _REGISTRY:
        raise ValueError(f"multi-station method {method.name!r} is already registered")
    _REGISTRY[method.name] = method
    return method


def multi_method_names() -> list[str]:
    """The registered multi-station solvers, in registration order.

    Returns
    -------
    list of str
    """
    return list(_REGISTRY)


def get_multi_method(name: str | MultiMethod) -> MultiMethod:
    """A solver by name.

    Parameters
    ----------
    name : str or MultiMethod

    Returns
    -------
    MultiMethod
        ValueError for an unknown name, listing the known ones.
    """
    if isinstance(name, MultiMethod):
        return name
    if not isinstance(name, str) or name not in _REGISTRY:
        raise ValueError(f"unknown multi-station method {name!r}; known: {list(_REGISTRY)}")
    return _REGISTRY[name]
