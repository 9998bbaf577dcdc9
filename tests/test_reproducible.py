"""The same numbers on every machine: cases from the seed alone, and a report that does
not change with the SIMD level numpy dispatches to.

The committed table (tests/data/case_digests.json) holds each family's SHA-256 case
digest at 8 cases per sweep point, per data dtype; `roundoff cases --hash --instances 8`
prints the same table on any machine. A subprocess regenerates every family with numpy's
dispatched SIMD features turned off (NPY_DISABLE_CPU_FEATURES) and must agree bit for
bit; so must a whole quick report, outside its Cost section (timings) and its figure
links (the second run draws none; the numbers are all in the text).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT, widest_dispatched_features

TABLE = Path(__file__).parent / "data" / "case_digests.json"
INSTANCES = 8

_DIGESTS = """
import json, sys
from roundoff import cases
from roundoff.cases.digest import family_digest, multi_family_digest
from roundoff.cases.multistation import load_multi_families
n = int(sys.argv[1])
out = {}
for name, fam in cases.load_families().items():
    for dt in fam.dtypes:
        out[f"{name}/{dt}"] = family_digest(fam, dt, n)
for name, fam in load_multi_families().items():
    for dt in ("float32", "float64"):
        out[f"multi/{name}/{dt}"] = multi_family_digest(fam, dt, n)
print(json.dumps(out, indent=1, sort_keys=True))
"""


def _digests(env: dict[str, str] | None = None) -> dict[str, str]:
    done = subprocess.run(
        [sys.executable, "-c", _DIGESTS, str(INSTANCES)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return dict(json.loads(done.stdout))


def test_every_family_matches_the_committed_digest_table() -> None:
    committed = json.loads(TABLE.read_text())
    got = _digests()
    assert set(got) == set(committed), set(got) ^ set(committed)
    assert {k for k in got if got[k] != committed[k]} == set()


def test_cases_are_bit_identical_with_the_dispatched_simd_features_off() -> None:
    disabled = widest_dispatched_features()
    env = dict(os.environ, NPY_DISABLE_CPU_FEATURES=" ".join(disabled))
    probe = subprocess.run(
        [
            sys.executable,
            "-c",
            "from numpy._core._multiarray_umath import __cpu_features__ as f; "
            f"print(sum(bool(f.get(x)) for x in {disabled!r}))",
        ],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    assert probe.stdout.strip() == "0"  # the features really are off in the subprocess
    assert _digests(env) == _digests()


def test_the_digest_changes_when_one_case_changes() -> None:
    from roundoff import cases
    from roundoff.cases.digest import family_digest

    fam = cases.load_families()["generic"]
    a = family_digest(fam, "float64", 4)
    moved = fam.__class__(**{**fam.__dict__, "seed": fam.seed + 1})
    assert family_digest(moved, "float64", 4) != a
    assert family_digest(fam, "float32", 4) != a
    assert family_digest(fam, "float64", 4) == a


def _without_cost(md: str) -> str:
    return re.sub(r"\n## Cost.*?(?=\n## |\Z)", "\n", md, flags=re.S)


@pytest.mark.xdist_group("quick_report")
def test_quick_report_is_identical_with_the_dispatched_simd_features_off(quick_reports) -> None:
    assert quick_reports.other_code == 0, quick_reports.other_log[-2000:]
    # Each Reproduce line names its run's folder; the two runs have their own.
    here, other = (
        (rep / "README.md").read_text().replace(f"--from {(rep.parent / 'run').as_posix()} ", "")
        for rep in (quick_reports.here, quick_reports.other)
    )
    assert "--only recommendation-1`" in here and "--from" not in here + other
    assert "## Cost" in here and "## Recommendation" in here
    assert "](figures/" in here and "](figures/" not in other
    # The second run draws no figures (tests/conftest.py): without each figure's block
    # (image, caption, reproduce line) every line must agree.
    figures = re.compile(
        r"^!\[(.*)\]\(figures/[^)]*\)\n\n\*\1\*\n(?:\nReproduce: `[^`\n]*`\n)?(?:\n|\Z)", re.M
    )
    drawn = len(figures.findall(here))
    assert drawn == here.count("](figures/") and drawn >= 10
    assert _without_cost(figures.sub("", here)).rstrip() == _without_cost(other).rstrip()
    # The two runs measured everything afresh (separate run folders): this is also the
    # check that two runs of one command agree.
    assert quick_reports.here.parent != quick_reports.other.parent
