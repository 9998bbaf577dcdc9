"""Every user mistake is answered in one line: exit status 2 for the command line, 1 for
data and files, no traceback; hostile family files are refused before anything runs."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from roundoff import cases, harness
from roundoff.cli import main

ROOT = Path(__file__).resolve().parent.parent
FAMILIES = ROOT / "cases"


def _answer(capsys, argv: list[str]) -> tuple[int, list[str]]:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = int(exc.code or 0)
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


def _one_line(capsys, argv, code, fragment):
    got, err = _answer(capsys, argv)
    assert got == code, (argv, got, err)
    assert len(err) == 1, err
    assert "Traceback" not in err[0] and fragment in err[0], err


@pytest.mark.parametrize(
    ("argv", "code", "fragment"),
    [
        (["sweep", "--method", "nope", "--out", "{tmp}/o"], 1, "nope"),
        (
            ["solve", "--stations", "0,0,0,1,0,0,0,1,0", "--ranges", "1,1,1", "--method", "x"],
            1,
            "x",
        ),
        (["sweep", "--method", "no_such_module:f", "--out", "{tmp}/o"], 1, "cannot import"),
        (["sweep", "--workers", "-1"], 2, "--workers"),
        (["sweep", "--instances", "0"], 2, "--instances"),
        (["sweep", "--instances", "-5"], 2, "--instances"),
        (["sweep", "--instances", "1e12"], 2, "--instances"),
        (["fuzz", "--method", "naive", "--keep", "0"], 2, "--keep"),
        (["fuzz", "--method", "naive", "--seconds", "-1"], 2, "--seconds"),
        (["errors", "--grid", "0"], 2, "--grid"),
        (
            ["recommend", "--stations", "0,0,0,4,0,0,0,4,0", "--region", "5,1,0,1,0,1"],
            2,
            "min ≤ max",
        ),
        (["recommend", "--stations", "0,0,0,4,0,0,0,4,0", "--region", "1,2,3"], 2, "6 comma"),
        (["cases", "--cases", "/nonexistent"], 1, "no such folder"),
        (["solve", "--stations", "0,0,0,1,0,0", "--ranges", "1,1,1"], 2, "9 comma"),
        (["solve", "--stations", "a,0,0,1,0,0,0,1,0", "--ranges", "1,1,1"], 2, "not a number"),
    ],
)
def test_each_mistake_is_one_line_with_a_nonzero_exit(capsys, tmp_path, argv, code, fragment):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    _one_line(capsys, argv, code, fragment)


def test_out_that_is_a_file_is_refused(capsys, tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    _one_line(capsys, ["sweep", "--family", "generic", "--out", str(f)], 1, "folder")


def test_negative_values_hex_floats_and_csv_headers_are_numbers(capsys, tmp_path):
    assert (
        main(["solve", "--stations", "0,0,0,0x1p2,0,0,0,4,0", "--ranges", "0x1.07p2,4.12,4.12"])
        == 0
    )
    capsys.readouterr()
    pts = tmp_path / "pts.csv"
    pts.write_text("x,y,z\n1,1,2\n-1,2,3\n0x1p0,1,1\n")
    assert main(["recommend", "--stations", "0,0,0,4,0,0,0,4,0", "--points", str(pts)]) == 0
    assert "3 points" in capsys.readouterr().out
    region = ["--region", "-10,30,-10,30,1,5", "--samples", "20"]
    assert main(["recommend", "--stations", "0,0,0,4,0,0,0,4,0", *region]) == 0
    assert "20 points" in capsys.readouterr().out


BASE = (
    'description = "d"\ngenerator = "generic"\ninstances = 5\nseed = 1\n'
    '[sweep]\nparameter = "none"\nvalues = [0.0]\n'
)


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ('name = "../../x"\n' + BASE, "no path"),
        ('name = "/abs/x"\n' + BASE, "no path"),
        ('name = "x"\n' + BASE.replace("instances = 5", "instances = 1000000000000"), "at most"),
        ('name = "x"\n' + BASE + "[parameters]\nmin_angle = 80\n", "min_angle"),
        ('name = "x"\n' + BASE.replace("values = [0.0]", "values = 5"), "list of numbers"),
        ('name = "x"\n' + BASE.replace("values = [0.0]", "values = [nan, inf]"), "finite"),
        (
            'name = "x"\n' + BASE.replace("values = [0.0]", "values = [0.0]\nstep = 2"),
            "unknown keys",
        ),
        (
            'name = "x"\n' + BASE.replace('"generic"', '"uwb"') + "[parameters]\nroom = 1.0\n",
            "room",
        ),
        (
            'name = "x"\n'
            + BASE.replace(
                "values = [0.0]", "logspace = { start = 1, stop = 2, points = 100000000 }"
            ),
            "at most",
        ),
        ('name = "x"\n' + BASE.replace('"generic"', "\"__import__('os')\""), "unknown generator"),
        ('name = "x"\n' + BASE.replace('"generic"', '"os:system"'), "unknown generator"),
        ("name = = broken", "not valid TOML"),
    ],
)
def test_hostile_family_files_are_refused_fast_and_write_nothing(tmp_path, text, fragment):
    folder = tmp_path / "cases"
    folder.mkdir()
    (folder / "x.toml").write_text(text, encoding="utf-8")
    t0 = time.perf_counter()
    with pytest.raises(cases.FamilyError, match=fragment.replace("(", r"\(")):
        cases.load_families(folder)
    assert time.perf_counter() - t0 < 1.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cases"]


def test_non_utf8_and_overflowing_replay_files_are_refused(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_bytes(b'name = "\xff\xfe"\n')
    with pytest.raises(cases.FamilyError, match="UTF-8"):
        cases.load_family(p)
    p.write_text(
        'name = "r"\ndescription = "d"\ngenerator = "replay"\ninstances = 1\nseed = 0\n'
        '[sweep]\nparameter = "rank"\nvalues = [0.0]\n'
        '[[cases]]\nstations = ["0x1p+99999", 0, 0, 1, 0, 0, 0, 1, 0]\nranges = [1, 1, 1]\n'
    )
    with pytest.raises(cases.FamilyError, match="finite hex float"):
        cases.load_family(p)


def test_user_solver_that_raises_or_lies_answers_invalid_rows_not_a_failed_batch(tmp_path):
    import roundoff
    from roundoff.core.status import Status

    mod = tmp_path / "bad_solvers_for_test.py"
    mod.write_text(
        "import numpy as np\n"
        "def raises(st, rg):\n    raise RuntimeError('boom')\n"
        "def wrong_shape(st, rg):\n    return np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(1)\n"
        "def bad_status(st, rg):\n"
        "    n = st.shape[0]\n    s = np.zeros(n, np.int64)\n    s[0] = 256\n    s[1] = -1\n"
        "    return np.ones((n, 3), st.dtype), np.ones((n, 3), st.dtype), s\n"
    )
    sys.path.insert(0, str(tmp_path))
    try:
        st = np.tile(np.array([[0.0, 0, 0], [4, 0, 0], [0, 4, 0]]), (3, 1, 1))
        rg = np.tile(np.sqrt([17.0, 17.0, 17.0]), (3, 1))
        for name, rows in (
            ("raises", [0, 1, 2]),
            ("wrong_shape", [0, 1, 2]),
            ("bad_status", [0, 1]),
        ):
            with pytest.warns(UserWarning, match=name):
                sol = roundoff.trilaterate(st, rg, method=f"bad_solvers_for_test:{name}")
            flags = sol.status.tolist()
            assert all(flags[i] == int(Status.INVALID_INPUT) for i in rows), (name, flags)
            assert np.isnan(sol.upper[rows]).all()
            if name == "bad_status":
                assert flags[2] == 0 and np.allclose(sol.upper[2], 1.0)
    finally:
        sys.path.remove(str(tmp_path))


def test_lsq_row_that_overflows_is_that_rows_status():
    import roundoff
    from roundoff.core.status import Status

    st = np.array([[[0.0, 0, 0], [4, 0, 0], [0, 4, 0]]] * 2)
    st[1] *= 1e200
    rg = np.array([np.sqrt([17.0, 17.0, 17.0])] * 2)
    rg[1] *= 1e200
    sol = roundoff.trilaterate(st, rg, method="lsq")
    assert int(sol.status[1]) != 0 and int(sol.status[0]) in (0, int(Status.NOT_CONVERGED))


def test_corrupt_truncated_and_substituted_blocks_are_measured_again(tmp_path):
    fam = cases.load_families()["needle"]
    kw = dict(instances=1000, workers=1)
    ref = harness.run([fam], ["stable"], ["float64"], out=tmp_path / "ref", **kw)
    out = tmp_path / "run"
    harness.run([fam], ["stable"], ["float64"], out=out, **kw)
    blocks = sorted((out / "chunks").glob("*.parquet"))
    assert len(blocks) >= 4
    blocks[0].write_bytes(blocks[0].read_bytes()[: len(blocks[0].read_bytes()) // 2])  # truncated
    data = bytearray(blocks[1].read_bytes())
    mid = len(data) // 2
    data[mid : mid + 64] = bytes(b ^ 0xFF for b in data[mid : mid + 64])  # 64 flipped bytes
    blocks[1].write_bytes(bytes(data))
    blocks[2].write_bytes(blocks[3].read_bytes())  # replaced by its neighbour
    blocks[4 if len(blocks) > 4 else 3].write_bytes(b"")  # zero length
    # A killed writer's temporary copy of a listed block: the store's own, removed. One of
    # a name the store does not list, or of a writer still running, is not the store's.
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    (out / "chunks" / f".{blocks[0].name}.{gone.pid}.tmp").write_bytes(b"junk")
    (out / "chunks" / f".notes.parquet.{gone.pid}.tmp").write_bytes(b"theirs")
    (out / "chunks" / f".{blocks[0].name}.{os.getppid()}.tmp").write_bytes(b"alive")
    said: list[str] = []
    table = harness.run(
        [fam], ["stable"], ["float64"], out=out, resume=True, notice=said.append, **kw
    )
    assert len(said) == 4, said
    assert table.equals(ref)
    left = sorted(p.name for p in (out / "chunks").glob(".*.tmp"))
    assert left == sorted(
        [f".notes.parquet.{gone.pid}.tmp", f".{blocks[0].name}.{os.getppid()}.tmp"]
    )


def test_a_second_concurrent_sweep_into_one_folder_is_refused(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    # A live process holds the lock: our own pid stands for it.
    (out / ".lock").write_text(str(os.getppid()))
    with pytest.raises(ValueError, match="another sweep"):
        harness.run(["generic"], ["stable"], ["float64"], instances=5, out=out, workers=1)
    # A lock left by a process that is gone is taken over.
    (out / ".lock").write_text("999999999")
    harness.run(["generic"], ["stable"], ["float64"], instances=5, out=out, workers=1)
    assert not (out / ".lock").exists()


def test_a_new_configuration_removes_the_old_results_first(tmp_path):
    out = tmp_path / "run"
    harness.run(["generic"], ["stable"], ["float64"], instances=5, out=out, workers=1)
    assert (out / "results.parquet").exists()
    with pytest.raises(ValueError):
        harness.run(
            ["generic"], ["naive"], ["float64"], instances=5, out=out, workers=1, resume=True
        )
    # Not resumed: the old table goes before anything of the new one is measured.
    fam = cases.load_families()["generic"]
    harness.plan([fam], ["naive"])  # the new configuration is valid
    harness.run(["generic"], ["naive"], ["float64"], instances=5, out=out, workers=1)
    methods = set(pq.read_table(out / "results.parquet").column("method").to_pylist())
    assert methods == {"naive"}


def test_the_same_cases_folder_by_another_path_is_the_same_sweep(tmp_path):
    a = cases.load_families(FAMILIES)["generic"]
    b = cases.load_families(Path(os.path.relpath(FAMILIES)))["generic"]
    out = tmp_path / "run"
    harness.run([a], ["stable"], ["float64"], instances=5, out=out, workers=1)
    harness.run([b], ["stable"], ["float64"], instances=5, out=out, workers=1, resume=True)


def test_ctrl_c_prints_one_line_with_the_resume_command(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "roundoff.cli",
        "sweep",
        "--family",
        "generic",
        "--localize",
        "--workers",
        "1",
        "--out",
        str(tmp_path / "o"),
    ]
    # A shell's background job inherits SIGINT ignored (and Python then never raises
    # KeyboardInterrupt): restore the default, as a terminal's Ctrl-C would find it.
    proc = subprocess.Popen(
        cmd,
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    # Interrupt once the first blocks are on disk (the sweep has started measuring).
    for _ in range(200):
        if len(list((tmp_path / "o" / "chunks").glob("*.parquet"))) >= 1:
            break
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "Traceback" not in err
    assert "--resume" in err.strip().splitlines()[-1]


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"ranges": np.array([1, 2, 3], dtype="m8[s]")}, "times"),
        ({"dtype": None}, "got None"),
        ({"ranges": np.ma.masked_array([4.0, 4.0, 4.0], mask=[1, 0, 0])}, "masked"),
    ],
)
def test_inputs_that_would_be_silently_wrong_raise_typeerror_naming_the_argument(kwargs, fragment):
    import roundoff

    args = {"ranges": np.sqrt([17.0, 17.0, 17.0]), **kwargs}
    with pytest.raises(TypeError, match=fragment):
        roundoff.trilaterate([[0, 0, 0], [4, 0, 0], [0, 4, 0]], **args)


def test_out_under_proc_is_one_line(capsys):
    _one_line(capsys, ["sweep", "--family", "generic", "--out", "/proc/roundoff-x"], 1, "")
