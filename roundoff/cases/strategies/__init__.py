"""Hypothesis strategies for near-degenerate trilateration inputs.

Each strategy draws ``(stations, ranges)``: numpy arrays of shape (3, 3) and
(3,) in the requested dtype, exactly the inputs :func:`roundoff.trilaterate`
and :func:`roundoff.truth.solve` take. They are meant for users' own test
suites as much as for ours::

    from hypothesis import given
    from roundoff.cases import strategies

    @given(strategies.near_plane(dtype="float32"))
    def test_my_solver_never_returns_nan(case):
        stations, ranges = case
        ...

Geometry is built in float64 (random orientation, position and scale), and
the ranges are the distances to a true point, rounded to the dtype; the
reference answer is then the exact solution of the rounded inputs.
"""

from __future__ import annotations

from typing import Any

from hypothesis import strategies as st

from roundoff.cases.strategies._shared import Case
from roundoff.cases.strategies.edges import (
    exact_collinear,
    exact_tangency,
    far_apex,
    mixed_magnitudes,
    range_ends,
)
from roundoff.cases.strategies.singularities import (
    both_singularities,
    exact_degeneracy,
    extreme_magnitudes,
    far_from_origin,
    inconsistent_ranges,
    near_plane,
    thin_triangle,
)

__all__ = [
    "Case",
    "any_case",
    "both_singularities",
    "exact_collinear",
    "exact_degeneracy",
    "exact_tangency",
    "extreme_magnitudes",
    "far_apex",
    "far_from_origin",
    "inconsistent_ranges",
    "mixed_magnitudes",
    "near_plane",
    "range_ends",
    "thin_triangle",
]


def any_case(dtype: Any = "float64") -> st.SearchStrategy[Case]:
    """Any of the strategies above.

    Parameters
    ----------
    dtype : float32 or float64
        The dtype of the drawn arrays.

    Returns
    -------
    hypothesis.strategies.SearchStrategy
        Of (stations (3, 3), ranges (3,)).
    """
    return st.one_of(
        thin_triangle(dtype=dtype),
        near_plane(dtype=dtype),
        both_singularities(dtype=dtype),
        far_from_origin(dtype=dtype),
        extreme_magnitudes(dtype=dtype),
        exact_degeneracy(dtype=dtype),
        inconsistent_ranges(dtype=dtype),
        far_apex(dtype=dtype),
        mixed_magnitudes(dtype=dtype),
        range_ends(dtype=dtype),
        exact_tangency(dtype=dtype),
        exact_collinear(dtype=dtype),
    )
