"""Where the bits go: the report's verdicts per family × evaluation from a localized sweep."""

from __future__ import annotations

import numpy as np
import pytest

from roundoff import cases, harness, report
from roundoff.localize import culprits as where

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def localized():
    table = harness.run(
        ["near_plane", "needle", "foot_near_edge"],
        ["naive", "formula12", "kahan", "stable"],
        ["float64"],
        instances=24,
        workers=1,
        localize_errors=True,
    )
    return table, where.culprits(report.columns(table))


def test_near_the_base_plane_D4_or_the_height_holds_the_loss(localized):
    _, found = localized
    for method, name in (("naive", "D4"), ("kahan", "D4"), ("stable", "height")):
        c = where.find(found, "near_plane", "float64", method)
        assert c is not None
        assert c.names[0][0] == name and c.names[0][1] > 0.8
        assert c.explained and c.recovered > 0.8 * c.median_bits
        assert c.share > 0.99


def test_identity_8_holds_kahans_loss_near_a_station_line(localized):
    _, found = localized
    c = where.find(found, "foot_near_edge", "float64", "kahan")
    assert c is not None and c.explained
    assert c.cm_recovered > 0.9 * c.median_bits
    # The foot is where it shows; B1, B2 (alone or as the pair) are where it comes from.
    assert {n for n, f in c.names if f >= 0.2} & {"B1", "B2", "B1+B2"}
    # formula12 computes B1, B2 as polynomials: nothing to localize on this family.
    assert where.find(found, "foot_near_edge", "float64", "formula12") is None


def test_a_backward_stable_evaluation_has_no_culprit_on_needles(localized):
    _, found = localized
    # stable either loses too little on needles to localize (it beats κ·u there since the
    # frame runs along the longest edge), or its loss has no culprit and ρ stays small.
    c = where.find(found, "needle", "float64", "stable")
    assert c is None or (
        not c.explained and c.median_rho <= where.RHO_FAULT and c.diagnosis.startswith("none")
    )
    # formula12 on needles: at fault (ρ ≫ 10), and not for its quantities alone.
    f12 = where.find(found, "needle", "float64", "formula12")
    assert f12 is not None and f12.median_rho > 100
    assert f12.diagnosis.startswith("formula (12) itself")
    assert f12.cm_recovered < 0.5 * f12.median_bits


def test_report_gains_the_section_and_cites_it_in_the_claims(localized):
    table, found = localized
    # The figure's panels are the families whose files give them the "where_figure" role.
    sections = report.build(table, cases.load_families(), "test")
    titles = [s.title for s in sections]
    assert "Where the bits go" in titles
    sec = sections[titles.index("Where the bits go")]
    figs = [b for b in sec.blocks if isinstance(b, report.Figure)]
    assert [f.name for f in figs] == ["where_float64.png"]
    assert figs[0].png.startswith(PNG)
    tables = [b for b in sec.blocks if isinstance(b, report.Table)]
    assert len(tables) == 1 and len(tables[0].rows) == len(found)
    claims = sections[titles.index("The paper's claims, measured")]
    kahan_claim = next(b for b in claims.blocks if isinstance(b, report.Table))
    assert kahan_claim.header[-1] == "why: where kahan's bits go"
    assert any("alone recovers" in row[-1] for row in kahan_claim.rows)


def test_an_unlocalized_table_gets_no_section():
    table = harness.run(["generic"], ["naive"], ["float64"], instances=4, workers=1)
    titles = [s.title for s in report.build(table, {}, "test", figures=False)]
    assert "Where the bits go" not in titles


# -- the rule's constants, each pinned by cases just inside and just outside it --------


def _losing(count, bits=10.0, rho=1.0, fixed=None):
    """A localized table of one group: ``count`` cases losing ``bits`` bits at ρ = ``rho``
    (float64 data and arithmetic), with e_u(fixed) = 2^(bits - recovered) for each
    intermediate in ``fixed`` (name -> bits recovered) and no value for the others."""
    n = count
    e_u = np.full(n, 2.0**bits)
    cols = {
        "family": np.array(["f"] * n, dtype=object),
        "precision": np.array(["float64"] * n, dtype=object),
        "method": np.array(["m"] * n, dtype=object),
        "dtype": np.array(["float64"] * n, dtype=object),
        "compute_dtype": np.array(["float64"] * n, dtype=object),
        "e_u": e_u,
        "bits_lost": np.full(n, bits),
        "rho": np.full(n, rho),
        "fixed_CM": np.full(n, np.nan),
    }
    for k in where.SINGLE:
        rec = (fixed or {}).get(k)
        cols[f"fixed_{k}"] = np.full(n, np.nan) if rec is None else np.full(n, 2.0 ** (bits - rec))
    return cols


def test_within_tie_bits_the_cayley_menger_quantity_is_named_before_the_height():
    # D4 recovers 0.4 (inside) or 0.6 bit (outside TIE_BITS = 0.5) less than the height.
    assert where.TIE_BITS == 0.5
    inside = where.culprits(_losing(20, fixed={"D4": 9.6, "height": 10.0}))
    outside = where.culprits(_losing(20, fixed={"D4": 9.4, "height": 10.0}))
    assert inside[0].name == "D4" and inside[0].recovered == pytest.approx(9.6)
    assert outside[0].name == "height" and outside[0].recovered == pytest.approx(10.0)


def test_only_cases_losing_loss_bits_or_more_are_localized():
    assert where.LOSS_BITS == 4.0
    at = where.culprits(_losing(20, bits=4.0, fixed={"D4": 4.0}))
    below = where.culprits(_losing(20, bits=3.9, fixed={"D4": 3.9}))
    assert len(at) == 1 and at[0].cases == 20 and at[0].median_bits == pytest.approx(4.0)
    assert below == []


def test_a_spread_loss_is_the_problems_conditioning_only_up_to_rho_fault():
    # Nothing single recovers half the loss (2 of 10 bits): the median ρ decides.
    assert where.RHO_FAULT == 10.0
    calm = where.culprits(_losing(20, rho=9.5, fixed={"foot": 2.0, "height": 2.0}))
    wild = where.culprits(_losing(20, rho=10.5, fixed={"foot": 2.0, "height": 2.0}))
    assert not calm[0].explained and calm[0].diagnosis.startswith("none: spread")
    assert wild[0].diagnosis == "spread over foot, height, normal"
