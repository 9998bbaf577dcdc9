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


FAMS = cases.load_families()


def _geometry(name, instances=6):
    b = FAMS[name].generate("float64", instances=instances)
    st, pt = b.stations, b.points
    v1, v2 = st[:, 1] - st[:, 0], st[:, 2] - st[:, 0]
    n = np.cross(v1, v2)
    edges = np.stack(
        [
            np.linalg.norm(v1, axis=1),
            np.linalg.norm(v2, axis=1),
            np.linalg.norm(st[:, 2] - st[:, 1], axis=1),
        ],
        axis=1,
    )
    L = edges.max(axis=1)
    rel_area = 0.5 * np.linalg.norm(n, axis=1) / L**2
    height = np.einsum("ij,ij->i", pt - st[:, 0], n) / np.linalg.norm(n, axis=1)
    return b, edges, L, rel_area, height


def test_every_required_family_is_shipped():
    assert set(FAMS) == {
        "generic",
        "near_plane",
        "needle",
        "cap",
        "both",
        "far",
        "large",
        "foot_near_edge",
        "paper_fig4a",
        "paper_fig4b",
        "uwb",
        "aeronautical",
        "far_apex",
        "mixed_magnitudes",
        "near_overflow_f32",
        "near_overflow_f64",
        "all_subnormal_f32",
        "all_subnormal_f64",
        "subnormal_spacing_f32",
        "subnormal_spacing_f64",
        "tangent",
        "collinear",
    }


def test_far_apex_puts_one_station_value_times_farther_than_the_pair_in_any_order():
    b = FAMS["far_apex"].generate("float64", instances=200)
    d = np.linalg.norm(b.stations[:, [0, 0, 1]] - b.stations[:, [1, 2, 2]], axis=2)
    ratio = d.max(axis=1) / d.min(axis=1)
    # far / pair = value / (pair length 0.5–1), up to the pair's offset from the origin.
    assert np.all((ratio / b.values > 0.9) & (ratio / b.values < 2.5))
    # The far station is not always p1 (the order is shuffled per case).
    far = np.argmax(np.linalg.norm(b.stations, axis=2), axis=1)
    assert set(far.tolist()) == {0, 1, 2}


def test_range_end_families_reach_the_ends_of_their_dtypes():
    top = FAMS["near_overflow_f32"].generate("float32", instances=50)
    assert np.isfinite(top.ranges).all() and top.ranges.max() > 2.0**126
    sub = FAMS["all_subnormal_f32"].generate("float32", instances=50)
    assert np.abs(sub.stations.astype(np.float32)).max() < np.finfo(np.float32).tiny
    assert sub.ranges.max() < np.finfo(np.float32).tiny
    assert FAMS["all_subnormal_f64"].dtypes == ("float64",)
    spacing = FAMS["subnormal_spacing_f64"].generate("float64", instances=50)
    assert np.abs(spacing.stations).min(axis=(1, 2)).max() > 2.0**-1010
    assert spacing.ranges.max() < 2.0**-1019


def test_tangent_family_is_exactly_tangent_at_zero_ulps_and_straddles_it_at_one():
    from roundoff import truth

    for dtype in ("float32", "float64"):
        b = FAMS["tangent"].generate(dtype, instances=100)
        ref = truth.solve(b.stations.astype(dtype), b.ranges, dtype=dtype)
        signs = {v: set(ref.sign_D4[b.values == v].tolist()) for v in (-1.0, 0.0, 1.0)}
        assert signs[0.0] == {0}
        # One ulp either way always leaves the tangency, to either side (it depends on
        # the geometry which ranges' growth opens the intersection).
        assert signs[-1.0] == {-1, 1} and signs[1.0] == {-1, 1}


def test_collinear_family_is_exactly_degenerate_after_rounding():
    from roundoff import truth
    from roundoff.core.status import Status

    for dtype in ("float32", "float64"):
        b = FAMS["collinear"].generate(dtype, instances=100)
        ref = truth.solve(b.stations.astype(dtype), b.ranges, dtype=dtype)
        assert (ref.status == int(Status.DEGENERATE_STATIONS)).all()


def test_near_plane_heights_match_the_sweep_values():
    b, _, L, _, h = _geometry("near_plane")
    assert np.allclose(np.abs(h) / L, b.values, rtol=1e-9, atol=2e-15)
    assert (b.values == 0).sum() == 6 and set(np.round(np.log10(b.values[b.values > 0]))) == set(
        range(-15, 0)
    )


@pytest.mark.parametrize("name", ["needle", "cap"])
def test_thin_triangles_have_the_relative_area_of_the_sweep(name):
    b, edges, L, area, _ = _geometry(name)
    sel = b.values >= 1e-10  # below that, rotating and rounding the stations dominates
    # needles: A/L² = ε sin φ / 2 only to first order in ε
    small = sel & (b.values <= (1e-3 if name == "needle" else 1.0))
    assert np.allclose(area[small], b.values[small], rtol=1e-2 if name == "needle" else 1e-4)
    short = edges.min(axis=1) / L
    if name == "needle":  # one short edge: ε = 2 a / sin φ ≤ 4 a
        assert np.all(short[sel] <= 4.0001 * b.values[sel])
    else:  # caps: every edge long, the largest angle near 180°
        assert np.all(short >= 0.19)
        mid = np.sort(edges, axis=1)
        deficit = (mid[:, 0] + mid[:, 1] - mid[:, 2]) / L
        assert np.all(deficit[sel] <= 100 * b.values[sel] ** 2 + 1e-15)


def test_both_family_is_thin_and_flat_at_once():
    b, _, L, area, h = _geometry("both")
    sel = b.values >= 1e-12
    assert np.allclose(area[sel], b.values[sel], rtol=1e-3)
    # axis-permutation orientation keeps the plane exact: heights match at every value
    assert np.allclose(np.abs(h) / L, b.values, rtol=1e-12, atol=0)


def test_far_family_offsets_and_large_family_sizes():
    b, _, L, _, _ = _geometry("far")
    centre = np.linalg.norm(b.stations.mean(axis=1), axis=1)
    # The configurations are centred on the origin before the translation: the centroid is
    # the offset itself, up to rounding.
    assert np.allclose(centre, b.values * 1.0, rtol=1e-12, atol=1e-12)
    b, _, L, _, _ = _geometry("large")
    assert np.allclose(L, b.values, rtol=1e-12)


def test_foot_near_edge_distance_matches_the_sweep():
    b, _, L, _, h = _geometry("foot_near_edge")
    st, pt = b.stations, b.points
    n = np.cross(st[:, 1] - st[:, 0], st[:, 2] - st[:, 0])
    n /= np.linalg.norm(n, axis=1)[:, None]
    foot = pt - h[:, None] * n
    d = []
    for k in (1, 2):
        line = st[:, k] - st[:, 0]
        line /= np.linalg.norm(line, axis=1)[:, None]
        rel = foot - st[:, 0]
        d.append(np.linalg.norm(rel - np.einsum("ij,ij->i", rel, line)[:, None] * line, axis=1))
    d = np.stack(d) / L
    # The foot is at δ from the chosen line (and maybe nearer the other, close to p1).
    assert np.all(np.min(np.abs(d - b.values), axis=0) <= 1e-6 * b.values + 1e-14)


def test_paper_setups():
    a = FAMS["paper_fig4a"].generate("float64")
    assert a.ranges.shape[0] == 81 * 81
    assert np.allclose(np.linalg.norm(a.stations[0, :, :2], axis=1), 1000)
    assert np.allclose(a.stations[..., 2], 0) and np.allclose(a.points[:, 2], 8000)
    assert np.abs(a.points[:, :2]).max() == 4000
    b = FAMS["paper_fig4b"].generate("float64", instances=100)
    assert np.allclose(b.points[:, 2], 0) and np.ptp(b.stations[0, :, 1]) <= 50


def test_deployments():
    u = FAMS["uwb"].generate("float64", instances=300)
    d = np.linalg.norm(u.stations[:, [1, 2, 2]] - u.stations[:, [0, 0, 1]], axis=2)
    assert d.min() >= 3 - 1e-3 and d.max() <= 10 + 1e-3
    mm = u.stations * 1000
    assert np.allclose(mm, np.round(mm), atol=1e-6)  # surveyed to the millimetre
    assert u.points[:, 2].min() >= 0 and u.points[:, 2].max() <= 2
    a = FAMS["aeronautical"].generate("float64", instances=300)
    d = np.linalg.norm(a.stations[:, [1, 2, 2]] - a.stations[:, [0, 0, 1]], axis=2)
    assert d.min() >= 20e3 and d.max() <= 60e3
    far = np.linalg.norm(a.points[:, :2], axis=1)
    assert far.min() >= 79e3 and far.max() <= 121e3
    assert 3e3 <= a.points[:, 2].min() and a.points[:, 2].max() <= 12e3


def test_blocks_do_not_depend_on_how_the_family_is_generated():
    fam = FAMS["near_plane"]
    whole = fam.generate("float32", instances=7)
    i, blk, count = fam.blocks(7)[5]
    part = fam.generate_block("float32", i, blk, count, 7)
    sel = np.isin(whole.case_ids, part.case_ids)
    np.testing.assert_array_equal(whole.ranges[sel], part.ranges)
