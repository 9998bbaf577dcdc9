"""Sweeps: schema, reproducibility, interruption and resume, pluggable executors."""

from __future__ import annotations

import importlib
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pyarrow.parquet as pq
import pytest

from roundoff import cases, harness, method_names

FAMS = ["generic", "near_plane"]


def same_table(a, b) -> bool:
    """Bitwise-equal tables (NaN equal to NaN), same schema, same row order."""
    if a.schema != b.schema or a.num_rows != b.num_rows:
        return False
    for name in a.column_names:
        x = a.column(name).to_numpy(zero_copy_only=False)
        y = b.column(name).to_numpy(zero_copy_only=False)
        if x.dtype.kind == "f":
            bits = np.int64 if x.dtype.itemsize == 8 else np.int32
            if not np.array_equal(x.view(bits), y.view(bits)):
                return False
        elif not np.array_equal(x, y):
            return False
    return True


def _run(**kw):
    return harness.run(FAMS, ["formula12", "kahan"], ["float32", "mixed"], instances=8, **kw)


def test_rows_cover_every_case_method_and_precision():
    t = _run(workers=1)
    assert t.schema == harness.SCHEMA
    n_cases = 8 + 16 * 8
    assert t.num_rows == n_cases * 2 * 2
    cols = {
        c: t.column(c).to_numpy(zero_copy_only=False)
        for c in ("method", "precision", "dtype", "compute_dtype", "kappa", "rho", "e_u")
    }
    assert set(cols["method"]) == {"formula12", "kahan"}
    mixed = cols["precision"] == "mixed"
    assert set(cols["dtype"][mixed]) == {"float32"} and set(cols["compute_dtype"][mixed]) == {
        "float64"
    }


def test_table_errors_agree_with_an_independent_mpmath_measurement():
    # Recompute e_u of a few answered rows from scratch — the exact branches at 200 bits
    # in mpmath, the evaluation run anew — and compare with what the table holds.
    import mpmath

    import roundoff
    from roundoff import truth

    fam = cases.load_families()["needle"]
    t = harness.run([fam], ["formula12"], ["float64"], instances=6, workers=1)
    cols = {c: t.column(c).to_numpy(zero_copy_only=False) for c in t.column_names}
    b = fam.generate("float64", instances=6)
    checked = 0
    for row in np.flatnonzero(~cols["lost"] & (cols["truth_status"] == 0))[::7][:6]:
        i = int(np.flatnonzero(b.case_ids == cols["case_id"][row])[0])
        st, rg = b.stations[i], b.ranges[i]
        ref = truth.solve(st, rg)
        sol = roundoff.trilaterate(st, rg, method="formula12")
        with mpmath.workprec(200):
            err = max(
                mpmath.sqrt(sum((mpmath.mpf(float(p[k])) - e[k]) ** 2 for k in range(3)))
                for p, e in ((sol.upper, ref.upper), (sol.lower, ref.lower))
            )
            S = max(
                [abs(mpmath.mpf(float(x))) for x in st.ravel()]
                + [abs(e[k]) for e in (ref.upper, ref.lower) for k in range(3)]
            )
            e_u = float(err / (S * mpmath.mpf(2) ** -53))
        assert cols["e_u"][row] == pytest.approx(e_u, rel=1e-9, abs=1e-12)
        assert cols["rho"][row] == pytest.approx(e_u / max(cols["kappa"][row], 1.0), rel=1e-9)
        checked += 1
    assert checked >= 4


def test_same_seeds_same_numbers_whatever_the_executor(tmp_path):
    a = _run(workers=1)
    with ThreadPoolExecutor(max_workers=3) as ex:
        b = _run(executor=ex)
    assert same_table(a, b)  # bit for bit, in the same row order


def test_interrupted_sweep_resumes_to_the_same_table(tmp_path, monkeypatch):
    run_module = importlib.import_module("roundoff.harness.run")

    monkeypatch.setattr(run_module, "GROUP_CASES", 8)  # one sweep value per task
    full = _run(workers=1)
    out = tmp_path / "run"
    calls = {"n": 0}

    def interrupt(done, total):
        calls["n"] += 1
        if calls["n"] == 6:  # after a few blocks have been written
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _run(workers=1, out=out, progress=interrupt)
    kept = list((out / "chunks").glob("*.parquet"))
    assert 0 < len(kept) < len(harness.plan(FAMS, ["formula12", "kahan"], ["float32", "mixed"], 8))
    seen = []
    resumed = _run(workers=1, out=out, resume=True, progress=lambda d, t: seen.append(d))
    assert seen[0] > 0  # the kept blocks were not recomputed
    assert same_table(resumed, full)
    assert same_table(pq.read_table(out / "results.parquet"), full)


def test_resume_refuses_a_different_configuration(tmp_path):
    harness.run(["generic"], ["naive"], ["float64"], instances=3, out=tmp_path, workers=1)
    with pytest.raises(ValueError, match="different sweep configuration"):
        harness.run(
            ["generic"], ["kahan"], ["float64"], instances=3, out=tmp_path, resume=True, workers=1
        )


def test_unknown_names_are_rejected():
    with pytest.raises(ValueError, match="unknown family"):
        harness.plan(["nope"])
    with pytest.raises(ValueError, match="unknown method"):
        harness.plan(["generic"], ["nope"])
    with pytest.raises(ValueError, match="unknown precision"):
        harness.plan(["generic"], None, ["float16"])


def test_default_process_pool_matches_in_process_run():
    a = harness.run(
        ["generic"], method_names(expensive=False), ["float64"], instances=40, workers=1
    )
    b = harness.run(
        ["generic"], method_names(expensive=False), ["float64"], instances=40, workers=2
    )
    assert same_table(a, b)


def test_dask_distributed_executor_runs_the_same_sweep():
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        b = _run(executor=client.get_executor())
    assert same_table(b, _run(workers=1))


def test_localized_sweep_adds_columns_and_changes_nothing_else():
    fams, methods = ["near_plane"], ["naive", "kahan", "frame"]
    plain = harness.run(fams, methods, ["float32", "float64"], instances=6, workers=1)
    loc = harness.run(
        fams, methods, ["float32", "float64"], instances=6, workers=1, localize_errors=True
    )
    assert loc.schema == harness.LOCALIZED_SCHEMA
    assert same_table(loc.select(harness.SCHEMA.names), plain)
    cols = {n: loc.column(n).to_numpy(zero_copy_only=False) for n in loc.column_names}
    assert all(cols[f.name].dtype == np.float32 for f in harness.WHERE_FIELDS)
    ok = np.isfinite(cols["e_u"])
    frame = cols["method"] == "frame"
    kahan = cols["method"] == "kahan"
    # Every method is attributed over foot, height, normal; only formula-(12) methods
    # over D3, D4, B1, B2 (and only kahan has the areas of identity (8)).
    assert np.isfinite(cols["fixed_height"][ok]).all()
    assert np.isnan(cols["fixed_D4"][frame]).all()
    assert np.isfinite(cols["fixed_D4"][ok & ~frame]).all()
    assert np.isfinite(cols["bits_D124"][ok & kahan]).all()
    assert np.isnan(cols["bits_D124"][~kahan]).all()
    # Near the base plane the height (D4 for formula (12)) holds nearly all of the loss.
    big = ok & (cols["bits_lost"] > 8)
    assert big.sum() > 10
    fixed = np.where(frame, cols["fixed_height"], cols["fixed_D4"])[big]
    assert np.median(1 - fixed / cols["e_u"][big]) > 0.99


def test_a_cache_restarts_when_the_configuration_changed(tmp_path):
    args = (["generic"], ["naive"], ["float64"])
    kw = {"instances": 3, "out": tmp_path, "workers": 1}
    harness.run(*args, **kw)
    with pytest.raises(ValueError, match="different sweep configuration"):
        harness.run(*args, **kw, resume=True, localize_errors=True)
    again = harness.run(*args, **kw, resume=True, localize_errors=True, restart_if_changed=True)
    assert again.schema == harness.LOCALIZED_SCHEMA
    assert same_table(pq.read_table(tmp_path / "results.parquet"), again)


def test_one_column_list_gives_the_schema_and_every_row(monkeypatch):
    from roundoff.harness import schema

    fam = cases.load_families()["near_plane"]
    batch = fam.generate_block("float32", 3, 0, 6)
    cols = harness.measure_batch(batch, "float32", ["float32", "mixed"], ["naive"], True)
    assert list(cols) == [c.name for c in schema.COLUMNS + schema.WHERE_COLUMNS]
    assert harness.LOCALIZED_SCHEMA.names == list(cols)
    assert all(c.doc for c in schema.COLUMNS + schema.WHERE_COLUMNS)
    assert all(v.shape == (12,) for v in cols.values())
    # A new metric is one entry of the list: the rows carry it without other changes.
    extra = schema.Column(
        "twice_e_u", harness.SCHEMA.field("e_u").type, "2 e_u", lambda m: 2 * m.judgement.e_u
    )
    monkeypatch.setattr(schema, "COLUMNS", (*schema.COLUMNS, extra))
    more = harness.measure_batch(batch, "float32", ["float32"], ["naive"])
    assert list(more)[-1] == "twice_e_u"
    np.testing.assert_array_equal(more["twice_e_u"], 2 * more["e_u"])


def test_kernel_shares_split_every_compiled_method_once_and_evenly():
    from roundoff.harness.run import _COMPILE_SECONDS, MULTI_KERNELS, kernel_shares
    from roundoff.methods import get_method

    names = method_names()
    compiled = {m for m in names if get_method(m).reference is not None}
    for parts in (1, 2, 3, 8):
        groups = kernel_shares([*names, "examples.my_solver:solve"], parts)
        flat = [m for g in groups for m in g]
        assert sorted(flat) == sorted(compiled)  # each once; no numpy_det, lsq, user solver
        assert len(groups) == min(parts, len(compiled))
        loads = [sum(_COMPILE_SECONDS.get(m, 5) for m in g) for g in groups]
        # Greedy longest-first: no group exceeds the lightest by more than the heaviest job.
        assert max(loads) - min(loads) <= max(_COMPILE_SECONDS.values())
        # The multi-station kernels go to exactly one group, and only when named.
        with_multi = kernel_shares([*names, MULTI_KERNELS], parts)
        assert sum(g.count(MULTI_KERNELS) for g in with_multi) == 1
        assert sorted(m for g in with_multi for m in g) == sorted([*compiled, MULTI_KERNELS])


def test_a_report_cache_keeps_its_blocks_but_not_their_concatenation(tmp_path):
    out = tmp_path / "cache"
    first = harness.run(["generic"], ["stable"], ["float64"], instances=30, out=out, workers=1)
    assert (out / "results.parquet").is_file()
    # Without results.parquet (a report's cache), the blocks are reused and a stale
    # concatenation is removed.
    again = harness.run(
        ["generic"],
        ["stable"],
        ["float64"],
        instances=30,
        out=out,
        resume=True,
        workers=1,
        results=False,
    )
    assert not (out / "results.parquet").exists()
    assert list((out / "chunks").glob("*.parquet"))
    assert again.equals(first)


def test_a_sweep_localizes_the_losing_cases_and_every_case_of_the_figure_families():
    """LOSS_BITS decides which rows carry the localization (the culprit verdicts read
    only those); the families drawn in the where-the-bits-go figure keep every row; and
    a row's values do not depend on which other rows were localized with it."""
    from roundoff.harness.measure import Task, measure_block
    from roundoff.localize.culprits import LOSS_BITS

    fams = cases.load_families()
    names = ["naive", "formula12"]
    both = 0
    for fam_name, everything in (("generic", False), ("collinear", False), ("needle", True)):
        fam = fams[fam_name]
        assert ("where_figure" in fam.roles) is everything
        index, block, count = next(iter(fam.blocks(8)))
        task = Task(fam, index, block, count, "float64", ("float64",), tuple(names), 8, True)
        part = measure_block(task)
        batch = fam.generate_block("float64", index, block, count)
        full = harness.measure_batch(batch, "float64", ["float64"], names, True)
        has = np.isfinite(part["fixed_foot"])
        loses = ~(full["bits_lost"] < LOSS_BITS)
        if everything:
            np.testing.assert_array_equal(has, np.isfinite(full["fixed_foot"]))
        else:
            assert not (has & ~loses).any()
            both += int(loses.any() and (~loses).any())
        for k in part:
            if k.startswith(("bits_", "fixed_")) and k != "bits_lost":
                np.testing.assert_array_equal(part[k][loses], full[k][loses])
    assert both >= 1  # a block with losing and non-losing rows was seen


def test_small_blocks_measured_together_give_the_same_table(monkeypatch):
    """Grouping a quick sweep's small blocks into one batch (GROUP_CASES) changes nothing
    in the table: same rows, same order, same bits, as every block measured alone."""
    run_module = importlib.import_module("roundoff.harness.run")

    fams = ["generic", "needle", "far"]
    tasks = harness.plan(fams, ["formula12", "stable"], ["float32", "mixed", "float64"], 6)
    assert all(t.cases <= run_module.GROUP_CASES for t in tasks)
    assert any(len(t.parts) > 1 for t in tasks)
    grouped = harness.run(
        fams, ["formula12", "stable"], instances=6, workers=1, localize_errors=True
    )
    monkeypatch.setattr(run_module, "GROUP_CASES", 1)
    alone = harness.plan(fams, ["formula12", "stable"], ["float32", "mixed", "float64"], 6)
    assert all(len(t.parts) == 1 for t in alone) and len(alone) > len(tasks)
    single = harness.run(
        fams, ["formula12", "stable"], instances=6, workers=1, localize_errors=True
    )
    assert same_table(grouped, single)
