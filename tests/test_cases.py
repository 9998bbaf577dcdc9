"""Family files: validation with clear errors, reproducible generation, exact ranges."""

from __future__ import annotations

import mpmath
import numpy as np
import pytest

from roundoff import cases


def test_shipped_families_load_and_are_reproducible():
    fams = cases.load_families()
    assert {"generic", "near_plane"} <= set(fams)
    a = fams["near_plane"].generate("float64", instances=4)
    b = fams["near_plane"].generate("float64", instances=4)
    np.testing.assert_array_equal(a.ranges, b.ranges)  # same seed, same bits
    assert a.values.shape == (64,) and a.values[-1] == 0.0


def test_ranges_are_correctly_rounded_exact_distances():
    fam = cases.load_families()["generic"]
    for dtype in ("float32", "float64"):
        b = fam.generate(dtype, instances=5)
        assert b.ranges.dtype == np.dtype(dtype)
        # The true points are not floats: the exact distance needs the hidden sub-ulp part,
        # but rounding it to the dtype must match a 300-bit evaluation of the float part
        # to within one ulp of the dtype.
        with mpmath.workprec(300):
            for i in range(3):
                d = mpmath.sqrt(
                    sum(
                        (mpmath.mpf(float(b.points[0, j])) - mpmath.mpf(float(b.stations[0, i, j])))
                        ** 2
                        for j in range(3)
                    )
                )
                ulp = float(np.spacing(np.array(float(d), dtype=dtype)))
                assert abs(float(b.ranges[0, i]) - float(d)) <= ulp


@pytest.mark.parametrize(
    ("patch", "message"),
    [
        ({"generator": "nope"}, "unknown generator"),
        ({"parameters": {"colour": 1.0}}, "no parameter 'colour'"),
        ({"parameters": {"size": "big"}}, "must be a number"),
        ({"instances": 0}, "instances"),
        ({"seed": -1}, "seed"),
        ({"sweep": {"values": [1.0]}}, "parameter"),
        ({"sweep": {"parameter": "h"}}, "no values"),
        ({"extra_key": 1}, "unknown keys"),
    ],
)
def test_bad_family_files_are_rejected_with_the_reason(patch, message):
    data = {
        "name": "x",
        "description": "d",
        "generator": "generic",
        "instances": 3,
        "seed": 1,
        "sweep": {"parameter": "none", "values": [0.0]},
    }
    data.update(patch)
    with pytest.raises(cases.FamilyError, match=message):
        cases.parse_family(data, "test.toml")


def test_missing_key_and_bad_toml_name_the_file(tmp_path):
    p = tmp_path / "f.toml"
    p.write_text('name = "x"\n')
    with pytest.raises(cases.FamilyError, match=r"f\.toml.*missing required key"):
        cases.load_family(p)
    p.write_text("name = \n")
    with pytest.raises(cases.FamilyError, match="not valid TOML"):
        cases.load_family(p)
