"""Multi-station edges: empty batches, ranges at the ends of the float range, and a truth
that never fails a batch."""

from __future__ import annotations

import numpy as np
import pytest

from roundoff import truth
from roundoff.core.status import Status
from roundoff.multi import get_multi_method, multi_method_names, multilaterate
from roundoff.truth import squared

TETRA = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])


@pytest.mark.parametrize("method", multi_method_names())
def test_an_empty_batch_is_answered_by_every_solver(method: str) -> None:
    for dt in get_multi_method(method).compute_dtypes:
        sol = multilaterate(np.zeros((2, 0, 5, 3)), np.zeros((2, 0, 5)), method=method, dtype=dt)
        assert sol.upper.shape == sol.lower.shape == (2, 0, 3)
        assert sol.status.shape == (2, 0) and sol.upper.dtype == np.dtype(dt)


@pytest.mark.parametrize("objective", ["range", "squared"])
def test_the_truth_answers_each_row_at_the_ends_of_the_range(objective: str) -> None:
    st = np.array([TETRA] * 3)
    rg = np.array([[1e300, 1e-300, 1e300, 1e-300], [1e240] * 4, [0.9, 0.8, 0.95, 1.1]])
    both = truth.multilaterate(st, rg, objective=objective)
    alone = truth.multilaterate(st[2:], rg[2:], objective=objective)
    assert both.status.shape == (3,)
    assert int(both.status[2]) == int(alone.status[0]) == 0
    assert np.array_equal(both.to_float64_pair()[0][0][2], alone.to_float64_pair()[0][0][0])


def test_a_case_whose_float_guess_overflows_does_not_fail_the_batch(monkeypatch) -> None:
    """A planted overflow in one case's squared solve: that row NOT_CONVERGED, the others
    exactly as without it."""
    st = np.array([TETRA] * 3)
    rg = np.array([[0.9, 0.8, 0.95, 1.1], [0.7, 0.9, 1.0, 1.05], [1.0, 1.1, 0.9, 0.8]])
    clean = truth.multilaterate(st, rg, objective="squared")
    plain = squared.squared_case
    seen: list[str] = []

    def planted(A, R, prec):  # type: ignore[no-untyped-def]
        key = repr(R)
        if key not in seen:
            seen.append(key)
        if seen.index(key) == 1:  # the second case, every time it is solved
            raise OverflowError("math range error")
        return plain(A, R, prec)

    monkeypatch.setattr(squared, "squared_case", planted)
    got = truth.multilaterate(st, rg, objective="squared")
    assert got.status.tolist() == [0, int(Status.NOT_CONVERGED), 0]
    a, b = clean.to_float64_pair()[0][0], got.to_float64_pair()[0][0]
    assert np.array_equal(a[[0, 2]], b[[0, 2]])
