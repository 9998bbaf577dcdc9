"""The scipy baselines run MINPACK through ``roundoff.methods.minpack.lm`` (leastsq's
direct call) instead of ``least_squares(method="lm")``: the same answers, bit for bit,
in about half the time."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

pytest.importorskip("scipy")

from roundoff import cases
from roundoff.cases.multistation import load_multi_families
from roundoff.methods import lsq, minpack
from roundoff.multi import iterative


def _least_squares(fun: Any, jac: Any, x0: Any, **tol: float) -> tuple[Any, bool]:
    from scipy.optimize import least_squares

    res = least_squares(fun, x0, jac=jac, method="lm", **tol)
    return res.x, bool(res.success)


def _bytes(out: Any) -> list[bytes]:
    return [np.ascontiguousarray(a).tobytes() for a in out]


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_lsq_baselines_answer_as_least_squares_does_on_every_family(
    dtype: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    batches = []
    for fam in cases.load_families().values():
        b = fam.generate(dtype, instances=1)
        with np.errstate(over="ignore"):
            batches.append((b.stations.astype(dtype), b.ranges.astype(dtype)))
    evaluations = (lsq.evaluate, lsq.evaluate_linear)
    with np.errstate(all="ignore"):
        ours = [_bytes(ev(st, rg)) for st, rg in batches for ev in evaluations]
        monkeypatch.setattr(minpack, "lm", _least_squares)
        theirs = [_bytes(ev(st, rg)) for st, rg in batches for ev in evaluations]
    assert len(ours) == 2 * len(cases.load_families())
    assert ours == theirs


def test_the_scipy_peer_answers_as_least_squares_does_on_every_multi_family(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """At each family's last (least degenerate) sweep value, every station count: in a
    flat valley MINPACK itself reads a stale value past the Jacobian's end and its point
    follows the process's allocations, whichever way it is called
    (docs/reproducibility.md#the-evaluations-under-study); there the status alone is
    compared, here the points too."""
    runs = []
    for mf in load_multi_families().values():
        for n in mf.stations:
            mb = mf.generate("float64", n, len(mf.values) - 1, 3)
            w = None if mb.anchor_noise is None else 1.0 / mb.station_sigma**2
            for objective in ("range", "squared"):
                runs.append((mb.stations, mb.ranges, objective, w))
    ours = [iterative.solve_scipy(*r) for r in runs]
    monkeypatch.setattr(minpack, "lm", _least_squares)
    theirs = [iterative.solve_scipy(*r) for r in runs]
    converged = 0
    for a, b in zip(ours, theirs, strict=True):
        assert a.status.tobytes() == b.status.tobytes()
        ok = a.status == 0
        converged += int(ok.sum())
        assert a.upper[ok].tobytes() == b.upper[ok].tobytes()
        assert a.lower[ok].tobytes() == b.lower[ok].tobytes()
    assert converged >= 2 * len(runs)


def test_lm_keeps_least_squares_answers_at_its_edges() -> None:
    """The evaluation limit (a double root: linear convergence, success False after
    100·n evaluations), a start whose residuals are not finite (ValueError), a stop on
    the gradient, and an exact fit."""

    def square(x: Any) -> Any:
        return np.array([x[0] ** 2, 3 * x[0] ** 2])

    def square_jac(x: Any) -> Any:
        return np.array([[2 * x[0]], [6 * x[0]]])

    def steep(x: Any) -> Any:
        return np.array([x[0] ** 2 - 2.0, np.exp(x[0]) - 1e300 * x[0], x[0] - 1.0])

    def steep_jac(x: Any) -> Any:
        return np.array([[2 * x[0]], [np.exp(x[0]) - 1e300], [1.0]])

    def line(x: Any) -> Any:
        return np.array([x[0] - 1.0, 2.0 * (x[0] - 1.0)])

    def line_jac(x: Any) -> Any:
        return np.array([[1.0], [2.0]])

    seen = []
    with np.errstate(all="ignore"):
        for fun, jac, x0 in (
            (square, square_jac, 1.0),
            (steep, steep_jac, 3.0),
            (line, line_jac, 5.0),
        ):
            x, ok = minpack.lm(fun, jac, np.array([x0]))
            rx, rok = _least_squares(fun, jac, np.array([x0]))
            assert x.tobytes() == rx.tobytes() and ok == rok
            seen.append(ok)
        for lm in (minpack.lm, _least_squares):
            with pytest.raises(ValueError, match="not finite"):
                lm(steep, steep_jac, np.array([1e300]))
    assert seen == [False, True, True]
    assert minpack.lm(line, line_jac, np.array([5.0]))[0][0] == 1.0
