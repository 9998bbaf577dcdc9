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

    def planted(A, R, prec, W=None):  # type: ignore[no-untyped-def]
        key = repr(R)
        if key not in seen:
            seen.append(key)
        if seen.index(key) == 1:  # the second case, every time it is solved
            raise OverflowError("math range error")
        return plain(A, R, prec, W)

    monkeypatch.setattr(squared, "squared_case", planted)
    got = truth.multilaterate(st, rg, objective="squared")
    assert got.status.tolist() == [0, int(Status.NOT_CONVERGED), 0]
    a, b = clean.to_float64_pair()[0][0], got.to_float64_pair()[0][0]
    assert np.array_equal(a[[0, 2]], b[[0, 2]])


def test_best_triple_in_chunks_chooses_exactly_as_all_at_once(monkeypatch) -> None:
    """The triples are chosen a bounded chunk of cases at a time: the same choice, bit for
    bit, as every case at once (each case's choice is its own)."""
    from roundoff.multi import triple

    rng = np.random.default_rng(5)
    st = rng.normal(size=(300, 9, 3))
    est = rng.normal(size=(300, 3))
    whole = triple.choose_triples(st, est)  # 300 × 84 triples: under one chunk
    monkeypatch.setattr(triple, "TRIPLES_PER_CHUNK", 84 * 7)  # 7 cases a chunk
    assert np.array_equal(triple.choose_triples(st, est), whole)
    monkeypatch.setattr(triple, "TRIPLES_PER_CHUNK", 1)  # one case a chunk
    assert np.array_equal(triple.choose_triples(st, est), whole)
    assert triple.choose_triples(st[:0], est[:0]).shape == (0, 3)


def test_best_triple_memory_is_bounded_at_25_stations() -> None:
    """3 000 cases at n = 25 (2 300 triples each, 27 chunks): peak allocation below 200 MB
    whatever the number of cases (every triple at once: 5.4 GB for 10⁴ cases)."""
    import tracemalloc

    from roundoff.multi import triple

    rng = np.random.default_rng(6)
    st = rng.normal(size=(3_000, 25, 3))
    est = rng.normal(size=(3_000, 3))
    tracemalloc.start()
    triple.choose_triples(st, est)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 200e6, peak


def _stations(n: int) -> str:
    rng = np.random.default_rng(n)
    return ",".join(f"{v:.3f}" for v in rng.uniform(0, 10, size=3 * n))


S4 = "0,0,0,10,0,0,0,10,0,10,10,0.5"


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--stations", "0,0,0,10,0,0,0,10,0,10,nan,0.5"], "--stations: station 4's y is nan"),
        (["--stations", S4, "--region=-1e308,1e308,-1,1,-1,1"], "--region: the box's sides"),
        (["--stations", S4, "--samples", "1000001"], "--samples: at most 1000000"),
        (["--stations", "0,0,0,4,0,0,0,4,0", "--samples", "999999999999"], "--samples: at most"),
        (["--stations", S4, "--sigma", "-1"], "--sigma: must be a finite number ≥ 0"),
        (["--stations", S4, "--sigma", "nan"], "--sigma: must be a finite number ≥ 0"),
        (["--stations", _stations(65)], "--stations: at most 64 stations, got 65"),
        (["--stations", "0,0,0,1e308,0,0,0,1e308,0"], "(the default region): the box's sides"),
    ],
)
def test_recommend_refuses_each_bad_argument_in_one_line(
    args: list[str], says: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from roundoff.cli import main

    assert main(["recommend", *args]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1, err


def test_recommend_takes_64_stations_and_a_million_samples_is_the_limit(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from roundoff.cli import main
    from roundoff.cli.single import MAX_SAMPLES

    assert MAX_SAMPLES == 1_000_000
    assert (
        main(["recommend", "--stations", _stations(64), "--samples", "2", "--sigma", "0.01"]) == 0
    )
    assert "advice: float64" in capsys.readouterr().out


@pytest.mark.parametrize("method", multi_method_names())
def test_every_scale_the_dtype_represents_gives_the_same_answer_scaled(method: str) -> None:
    """A 5-station case scaled by 2^k far outside the solvers' safe range (linear gave OK
    with (0, 0, 0) at 2^-600 in float64 and 2^-100 in float32): the answers are the same
    numbers times 2^k, bit for bit, with the same status, and as accurate as at scale 1."""
    from roundoff.multi.solve import SCALE_BAND

    rng = np.random.default_rng(3)
    st = rng.uniform(-1, 1, size=(1, 5, 3))
    p = rng.uniform(-0.5, 0.5, size=3)
    rg = np.sqrt(((st[0] - p) ** 2).sum(axis=1))[None]
    for dt in get_multi_method(method).compute_dtypes:
        band = SCALE_BAND[dt]
        top = 1000 if dt == "float64" else 120
        ks = [k for k in (-top, -top // 2, -band - 5, band + 5, top // 2, top)]
        base = multilaterate(st.astype(dt), rg.astype(dt), method=method, dtype=dt)
        got = [
            multilaterate(
                np.ldexp(st, k).astype(dt), np.ldexp(rg, k).astype(dt), method=method, dtype=dt
            )
            for k in ks
        ]
        back = [np.ldexp(g.upper.astype(np.float64), -k) for g, k in zip(got, ks, strict=True)]
        assert all(np.array_equal(b, back[0]) for b in back), (method, dt)
        assert all(g.status.tolist() == base.status.tolist() for g in got), (method, dt)
        tol = 1e-9 if dt == "float64" else 1e-3
        assert np.allclose(back[0], base.upper, rtol=0, atol=tol), (method, dt)


@pytest.mark.parametrize("dt", ["float32", "float64"])
def test_the_scale_band_is_pinned_just_inside_and_at_twice(dt: str, monkeypatch) -> None:
    """At 2^band (not rescaled) eigen is still right; with the band doubled, a case at
    2^(2·band − 1) is left unscaled and eigen's fourth powers overflow."""
    from roundoff.multi import solve as multi_solve

    rng = np.random.default_rng(3)
    st = rng.uniform(-1, 1, size=(1, 5, 3))
    p = rng.uniform(-0.5, 0.5, size=3)
    rg = np.sqrt(((st[0] - p) ** 2).sum(axis=1))[None]
    band = multi_solve.SCALE_BAND[dt]
    tol = 1e-9 if dt == "float64" else 1e-3
    base = multilaterate(st.astype(dt), rg.astype(dt), method="eigen", dtype=dt)

    def at(k: int) -> bool:
        s = multilaterate(
            np.ldexp(st, k).astype(dt), np.ldexp(rg, k).astype(dt), method="eigen", dtype=dt
        )
        back = np.ldexp(s.upper.astype(np.float64), -k)
        return s.status.tolist() == base.status.tolist() and np.allclose(back, base.upper, atol=tol)

    assert at(band - 1) and at(1 - band)  # max magnitude 2^(band-1)·[0.5, 1): inside
    assert at(2 * band - 1)  # outside: rescaled
    monkeypatch.setitem(multi_solve.SCALE_BAND, dt, 2 * band)
    assert not at(2 * band - 1)


def test_scipy_flags_what_the_other_solvers_flag() -> None:
    p = np.array([1.0, 2.0, 3.0])
    shapes = {
        "coplanar": np.array([[0, 0, 0], [4, 0, 0], [0, 4, 0], [4, 4, 0.0]]),
        "collinear": np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0.0]]),
        "coincident": np.array([[1, 1, 1]] * 4, dtype=float),
    }
    for name, st in shapes.items():
        rg = np.sqrt(((st - p) ** 2).sum(axis=1))
        ours = multilaterate(st, rg, method="scipy")
        peer = multilaterate(st, rg, method="eigen")
        flags = int(Status.COPLANAR_STATIONS) | int(Status.DEGENERATE_STATIONS)
        assert int(ours.status) & flags == int(peer.status) & flags != 0, name
        if name == "coplanar":  # the mirror of its point in the stations' plane z = 0
            assert np.allclose(ours.lower, ours.upper * [1, 1, -1], atol=1e-12)
        else:
            assert np.isnan(ours.upper).all(), name


def _symmetric_sets() -> list[tuple[np.ndarray, np.ndarray]]:
    """Mirror pairs about z = 0 off the plane (Beck's hard case), the symmetry of the
    ranges broken by ε: the minimizer's z is far from 0, and the pole formula's noise."""
    base = np.array([[0, 0, 1], [4, 0, 1], [0, 4, 1], [4, 4, 1.0]])
    out = []
    for h in (0.05, 0.3, 1.0, 3.0):
        st = np.concatenate([base * [1, 1, h], base * [1, 1, -h]]) - [2, 2, 0]
        for p in ([0.3, -0.2, 0.0], [1.5, 0.7, 0.0], [-1.0, 0.2, 0.0]):
            for off in (0.5, 2.0):
                rg = np.sqrt(((st - p) ** 2).sum(axis=1)) + off
                for eps in (1e-12, 1e-10, 1e-8, -1e-10):
                    r = rg.copy()
                    r[:4] += eps
                    out.append((st, r))
    return out


def test_eigen_near_the_hard_case_is_the_minimizer_not_noise() -> None:
    """eigen answered status OK with z = −0.05 (minimizer −1.04) or 2e7 off on these
    sets; now within 1e-8 of the exact minimizer, relative, wherever the truth answers."""
    sets = _symmetric_sets()
    st = np.array([s for s, _ in sets])
    rg = np.array([r for _, r in sets])
    sol = multilaterate(st, rg, method="eigen")
    exact_ = truth.multilaterate(st, rg, objective="squared")
    ok = exact_.status == 0
    assert ok.sum() >= 0.9 * len(sets)
    tu = exact_.to_float64()[0][ok]
    err = np.abs(sol.upper[ok] - tu).max(axis=1) / (1 + np.abs(tu).max(axis=1))
    assert (sol.status[ok] == 0).all()
    assert err.max() < 1e-8, err.max()


def test_exactly_symmetric_sets_are_answered_not_flagged_overflow() -> None:
    """Beck's hard case exactly (mirror pairs off a plane, ranges symmetric): eigen,
    gauss_newton and newton said OVERFLOW, a false flag; now a finite answer, one of the
    two mirror minimizers (as good for the squared objective as its mirror)."""
    base = np.array([[0, 0, 1], [4, 0, 1], [0, 4, 1], [4, 4, 1.0]])
    for h in (0.05, 1.0):
        st = np.concatenate([base * [1, 1, h], base * [1, 1, -h]]) - [2, 2, 0]
        rg = np.sqrt(((st - [0.3, -0.2, 0.0]) ** 2).sum(axis=1)) + 0.5
        for m in ("eigen", "gauss_newton", "newton"):
            sol = multilaterate(st[None], rg[None], method=m, objective="squared")
            assert not int(sol.status[0]) & int(Status.OVERFLOW), (h, m)
            x = sol.upper[0]
            assert np.isfinite(x).all() and abs(x[2]) > 0.5, (h, m, x)

            assert _squared_cost(x, st, rg) <= _squared_cost(x * [1, 1, -1], st, rg) * (
                1 + 1e-12
            ), (h, m)


def _squared_cost(x: np.ndarray, st: np.ndarray, rg: np.ndarray) -> float:
    return float(((((x - st) ** 2).sum(axis=1) - rg**2) ** 2).sum())


def test_blocks_measured_together_give_each_blocks_own_table(monkeypatch):
    """run_multi measures the blocks of one (n, dtype), across families, in one solver
    call (GROUP_CASES); each block's table must be the one it gets measured alone."""
    import numpy as np

    import roundoff.harness.multi as hm
    from roundoff.cases.multistation import load_multi_families

    fams = load_multi_families()
    noise, room = fams["m_noise"], fams["m_uwb_room"]
    n = noise.stations[0]
    assert n in room.stations
    members = [(noise, i) for i in range(len(noise.values))] + [(room, 0)]
    batches = [fam.generate("float64", n, i, 3) for fam, i in members]
    regimes = [fam.regime for fam, _ in members]
    names = ["linear_centred", "eigen", "gauss_newton", "newton", "best_triple", "srls"]
    together = hm.measure_blocks(batches, regimes, names, ["float64"])
    assert len(together) == len(batches) > 1
    for batch, table, regime in zip(batches, together, regimes, strict=True):
        alone = hm.measure_block(batch, regime, names, ["float64"])
        assert alone.num_rows == table.num_rows > 0
        for col in alone.column_names:
            a = alone.column(col).to_numpy(zero_copy_only=False)
            b = table.column(col).to_numpy(zero_copy_only=False)
            if a.dtype.kind == "f":
                np.testing.assert_array_equal(a, b)
            else:
                assert (a == b).all(), col
