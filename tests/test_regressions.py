"""Regression cases: each family's worst case of stable and compensated in the default
sweep (tests/data/worst-*.toml, exact hex floats) must not get worse — unless the
error stays within the problem's conditioning (ρ ≤ 1): an intended change of the
algorithm may move rounding errors around inside that bound, never beyond it."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from roundoff import cases, harness

DATA = Path(__file__).resolve().parent / "data"
FILES = sorted(DATA.glob("worst-*.toml"))


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_worst_case_per_family_does_not_regress(path):
    _, method, precision = path.stem.split("-")
    fam = cases.load_family(path)
    recorded = np.array([row["bits_lost"] for row in tomllib.loads(path.read_text())["cases"]])
    table = harness.run([fam], [method], [precision], workers=1)
    cols = {k: table.column(k).to_numpy(zero_copy_only=False) for k in table.column_names}
    bits, rho = cols["bits_lost"], cols["rho"]
    assert bits.shape == recorded.shape
    cap = 24.0 if precision == "float32" else 53.0
    # A case whose exact problem has no real solution is judged by its status alone.
    by_status = cols["truth_status"] != 0
    right = (cols["status"] == cols["truth_status"]) | cols["in_band"]
    better = bits <= np.minimum(recorded, cap) + 1e-9
    assert np.all(np.where(by_status, right, better | (rho <= 1.0))), (bits, recorded, rho)


def test_regression_files_cover_both_new_methods_and_precisions():
    stems = {p.stem for p in FILES}
    for m in ("stable", "compensated"):
        for p in ("float32", "float64"):
            assert f"worst-{m}-{p}" in stems
