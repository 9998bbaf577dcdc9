"""Least squares with more than three stations: the solvers people use, one registry.

``multilaterate`` is the entry point; every solver takes stations (N, n, 3) and
ranges (N, n) in the compute dtype and an objective, and returns a
:class:`roundoff.multi.registry.MultiOutput`. Their exact references are in
:mod:`roundoff.truth.multistation`.
"""

# Importing the solver modules registers them, in this order.
from roundoff.multi import linear, srls, eigen, iterative, triple, compensated  # noqa: F401, I001
from roundoff.multi.registry import MultiMethod, get_multi_method, multi_method_names
from roundoff.multi.solve import DEFAULT_MULTI_METHOD, MultiSolution, multilaterate

__all__ = [
    "DEFAULT_MULTI_METHOD",
    "MultiMethod",
    "MultiSolution",
    "get_multi_method",
    "multi_method_names",
    "multilaterate",
]
