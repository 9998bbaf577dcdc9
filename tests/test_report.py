"""The report and the recommendation: one failure rule, verdicts that follow from the
numbers, a reproducible cost-aware recommendation, a real web page."""

from __future__ import annotations

import itertools
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from roundoff import cases, harness, method_names, metrics, report, truth
from roundoff.analysis import recommend
from roundoff.cli import main
from roundoff.metrics import cost
from roundoff.report.context import Context
from roundoff.report.sections import claims

PNG = b"\x89PNG\r\n\x1a\n"
FAMILIES = cases.load_families()


@pytest.fixture(scope="module")
def small_table():
    return harness.run(
        ["near_plane", "paper_fig4a", "generic", "collinear"],
        None,
        list(harness.PRECISIONS),
        instances=9,
        workers=1,
    )


@pytest.fixture(scope="module")
def ops():
    return cost.operation_counts(method_names(expensive=False))


def test_report_has_every_section_and_valid_images(small_table, ops):
    timings = {m: {"float32": 10.0, "float64": 20.0} for m in method_names(expensive=False)}
    found = [
        {
            "method": "naive",
            "precision": "float32",
            "bits_lost": 70.3,  # recorded uncapped by an older version: shown capped
            "replayed": 12.0,
            "stations": "0x1p0",
            "ranges": "0x1p0",
            "file": "found/naive-float32.toml",
        }
    ]
    sections = report.build(small_table, FAMILIES, "test", ops=ops, timings=timings, found=found)
    titles = [s.title for s in sections]
    for needed in (
        "Recommendation",
        "The paper's claims, measured",
        "Summary by family",
        "Family `near_plane`",
        "Family `paper_fig4a`",
        "Family `generic`",
        "Worst cases found by fuzzing",
    ):
        assert needed in titles
    assert any(t.startswith("Cost") for t in titles)
    figs = [b for s in sections for b in s.blocks if isinstance(b, report.Figure)]
    names = {f.name for f in figs}
    assert {"near_plane.png", "paper_fig4a_heatmap.png", "cost_accuracy.png"} <= names
    assert all(f.png.startswith(PNG) and len(f.png) > 5000 for f in figs)
    md = report.to_markdown(sections)
    page = report.to_html(sections)
    assert "](figures/near_plane.png)" in md
    # The page links the figure files the Markdown links (a light page) ...
    assert "data:image" not in page
    assert all(f"src='figures/{f.name}'" in page for f in figs)
    # ... or embeds every one (one self-contained file).
    assert report.to_html(sections, figure_dir=None).count("data:image/png;base64,") == len(figs)
    assert "Measured verdict" in md and "Measured verdict" in page
    # Every family section says what its inputs span, single-point families included.
    generic = next(s for s in sections if s.title == "Family `generic`")
    assert any(isinstance(b, str) and b.startswith("Inputs:") for b in generic.blocks)
    assert any(isinstance(b, report.Table) for b in generic.blocks)
    # The fuzzing table caps what an older version recorded beyond the precision.
    fuzz = next(s for s in sections if s.title == "Worst cases found by fuzzing")
    row = next(b for b in fuzz.blocks if isinstance(b, report.Table)).rows[0]
    assert row[2] == "24" and row[3] == "12"


def test_no_table_shows_fewer_bits_than_the_precision_for_a_lost_case(small_table):
    cols = report.columns(small_table)
    lost = cols["lost"]
    assert lost.any()  # collinear-free near_plane in float32 loses some answers
    p = np.where(cols["dtype"] == "float32", 24.0, 53.0)
    np.testing.assert_array_equal(cols["bits_lost"][lost], p[lost])
    assert np.all(np.isinf(cols["rho"][lost])) and np.all(np.isinf(cols["e_u"][lost]))
    # Bits lost never exceed the precision, and status-judged rows carry none.
    assert np.nanmax(cols["bits_lost"] - p) <= 0
    assert np.isnan(cols["bits_lost"][cols["truth_status"] != 0]).all()


def _synthetic(
    bits: dict[str, float], lost: dict[str, float] | None = None, n: int = 200
) -> pa.Table:
    rng = np.random.default_rng(0)
    cols: dict[str, list] = {f.name: [] for f in harness.SCHEMA}
    for m, b in bits.items():
        x = np.minimum(b + 0.05 * rng.normal(size=n), 53.0)
        k = int(n * (lost or {}).get(m, 0.0))
        gone = np.zeros(n, dtype=bool)
        gone[:k] = True
        x = np.where(gone, 53.0, x)
        cols["family"] += ["generic"] * n
        cols["parameter"] += ["none"] * n
        cols["value"] += [0.0] * n
        cols["case_id"] += list(range(n))
        cols["seed"] += [0] * n
        cols["method"] += [m] * n
        cols["precision"] += ["float64"] * n
        cols["dtype"] += ["float64"] * n
        cols["compute_dtype"] += ["float64"] * n
        cols["e_u"] += list(np.where(gone, np.inf, 2.0**x))
        cols["bits_lost"] += list(x)
        cols["bits_of_error"] += list(x)
        cols["kappa"] += [1.0] * n
        cols["rho"] += list(np.where(gone, np.inf, 1.0))
        cols["status"] += list(np.where(gone, 8, 0))
        cols["truth_status"] += [0] * n
        cols["lost"] += list(gone)
        cols["in_band"] += [False] * n
        cols["exact_answer"] += list(~gone & (x <= 0))
    return harness.to_table({k: np.array(v) for k, v in cols.items()})


OPS = {"a": {"float64": 100.0}, "b": {"float64": 400.0}, "c": {"float64": 50.0}}


def test_recommendation_ranks_by_bits_and_picks_the_cheapest_within_one_bit():
    t = _synthetic({"a": 3.6, "b": 3.0, "c": 9.0})
    adv = recommend.advise(t, OPS)[0]
    assert adv.most_accurate == ["b"]
    assert adv.use == ["a"]  # 0.6 bit worse than b at p99, four times cheaper
    assert adv.pareto == ["c", "a", "b"]
    assert "most accurate: b" in adv.sentence()


def test_a_most_accurate_method_measured_on_a_subsample_shows_its_count():
    from roundoff.report.sections import recommendation

    # b (1000 cases) and a slow peer s (its subsample of 150) tie on accuracy.
    t = pa.concat_tables([_synthetic({"b": 3.0}, n=1000), _synthetic({"s": 3.0}, n=150)])
    ops = {"b": {"float64": 100.0}, "s": {"float64": 400.0}}
    ctx = Context(report.columns(t), FAMILIES, ops=ops, figures=False)
    row = recommendation.build(ctx)[0].blocks[1].rows[0]
    assert row[2] in ("any of b, s (n = 150)", "any of s (n = 150), b")


def test_ties_are_reported_as_ties_and_never_decided_by_order():
    t = _synthetic({"a": 5.0, "b": 5.1, "c": 9.0})
    same_cost = {m: {"float64": 100.0} for m in "abc"}
    adv = recommend.advise(t, same_cost)[0]
    assert set(adv.most_accurate) == {"a", "b"} and set(adv.use) == {"a", "b"}
    assert "a or b" in adv.sentence() or "b or a" in adv.sentence()
    # The same table with its rows in another order gives the same advice.
    cols = report.columns(t)
    order = np.argsort(cols["method"])[::-1]
    shuffled = harness.to_table({k: v[order] for k, v in cols.items()})
    again = recommend.advise(shuffled, same_cost)[0]
    assert again.most_accurate == adv.most_accurate and again.use == adv.use


def test_lost_answers_count_as_total_loss_in_the_recommendation():
    t = _synthetic({"a": 2.0, "b": 3.0}, lost={"a": 0.05})
    adv = recommend.advise(t, OPS)[0]
    assert adv.most_accurate == ["b"]
    assert adv.score("a").p99_bits == pytest.approx(53.0)
    assert adv.score("a").no_answer == pytest.approx(0.05)


def test_recommend_says_no_method_answers_on_collinear_stations(capsys):
    args = ["recommend", "--stations", "0,0,0,1,0,0,2,0,0", "--samples", "50"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "no method answers" in out
    assert "advice: use" not in out


def _claims_ctx(bits: dict[str, float]) -> Context:
    t = _synthetic(bits)
    cols = report.columns(t)
    cols["family"] = np.full(cols["family"].size, "needle", dtype=object)
    return Context(cols, FAMILIES, figures=False)


def test_kahan_verdict_is_both_fail_when_both_sides_lose_every_bit():
    for kahan in (52.9, 51.9, 46.0):  # a bit or several better, but nothing left either way
        ctx = _claims_ctx({"kahan": kahan, "naive": 53.0, "formula12": 53.0})
        _, table = claims.kahan_claim(ctx)
        assert table.rows and table.rows[0][8] == "both fail", kahan
    ctx = _claims_ctx({"kahan": 20.0, "naive": 30.0, "formula12": 31.0})
    _, table = claims.kahan_claim(ctx)
    assert table.rows[0][8].startswith("holds")


def test_the_kahan_tables_no_answer_says_how_much_the_band_holds_its_rho_leaves_out():
    def cell(band: int) -> tuple[list[str], str]:
        # 10% of kahan's cases lost (the first 20); the first `band` of them in the band.
        cols = dict(
            report.columns(
                _synthetic({"kahan": 20.0, "naive": 30.0, "formula12": 31.0}, lost={"kahan": 0.1})
            )
        )
        cols["family"] = np.full(cols["family"].size, "needle", dtype=object)
        kahan = np.flatnonzero(cols["method"] == "kahan")
        cols["in_band"] = cols["in_band"].copy()
        cols["in_band"][kahan[:band]] = True
        table = claims.kahan_claim(Context(cols, FAMILIES, figures=False))[1]
        return table.header, table.rows[0][3]

    header, half = cell(10)
    assert header[4] == "kahan p99 ρ (away from the band)"
    assert header[6] == "its p99 ρ (away from the band)"
    assert half == "10.0% (5.0% in the band)"
    assert cell(20)[1] == "10.0% (all in the band)"
    assert cell(0)[1] == "10.0%"


def test_a_p99_from_fewer_than_1000_cases_is_printed_with_its_count():
    from roundoff.analysis.table import P99_MIN_CASES, with_count
    from roundoff.report.sections import families

    assert P99_MIN_CASES == 1000
    assert with_count("2.5", 999) == "2.5 (n = 999)" and with_count("2.5", 1000) == "2.5"
    assert with_count("2.5", 1) == "2.5 (n = 1)" and with_count("—", 0) == "—"
    for n, marked in ((999, True), (1000, False)):
        cols = report.columns(_synthetic({"stable": 3.0}, n=n))
        row = families.family_table(cols, "generic").rows[0]
        assert row[3].endswith(f" (n = {n})") is marked  # p99 bits lost
        assert row[5].endswith(f" (n = {n})") is marked  # p99 ρ (none in the band)
        assert not row[2].endswith(")")  # a median needs no count
    # Rows judged by status alone (NaN bits) are not among a p99's cases.
    cols = dict(report.columns(_synthetic({"stable": 3.0}, n=1000)))
    cols["bits_lost"] = cols["bits_lost"].copy()
    cols["bits_lost"][:10] = np.nan
    assert families.family_table(cols, "generic").rows[0][3].endswith(" (n = 990)")
    # The claims mark theirs too: the Kahan table's p99 of 200 cases.
    ctx = _claims_ctx({"kahan": 20.0, "naive": 30.0, "formula12": 31.0})
    row = claims.kahan_claim(ctx)[1].rows[0]
    assert row[2].endswith(" (n = 200)") and row[5].endswith(" (naive) (n = 200)")


class _Page(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.ids: set[str] = set()
        self.links: list[str] = []
        self.stack: list[str] = []
        self.tables_outside_scroll = 0
        self.errors: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "a" and a.get("href", "").startswith("#"):
            self.links.append(a["href"][1:])
        if tag == "table" and not any(t.startswith("div.scroll") for t in self.stack):
            self.tables_outside_scroll += 1
        if tag not in ("meta", "img", "br"):
            self.stack.append(f"{tag}.{a.get('class', '')}" if tag == "div" else tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1].split(".")[0] != tag:
            self.errors.append(f"unbalanced </{tag}> after {self.stack[-3:]}")
            return
        self.stack.pop()


def _check_page(text: str) -> _Page:
    page = _Page()
    page.feed(text)
    assert not page.errors, page.errors[:3]
    assert not page.stack
    assert page.links and set(page.links) <= page.ids
    assert page.tables_outside_scroll == 0
    return page


def test_html_page_has_a_working_table_of_contents_and_scrolling_tables(small_table):
    sections = report.build(small_table, FAMILIES, "test", figures=False, reproduce="rr --only")
    page = _check_page(report.to_html(sections, {"commit": "abc123", "seeds": "generic 1001"}))
    assert "recommendation" in page.ids and "summary-by-family" in page.ids
    html = report.to_html(sections, {"commit": "abc123"})
    assert "<nav>" in html and "text-align:left" in html and "abc123" in html
    assert "Reproduce: <code>rr --only summary-1</code>" in html
    # Every section but the title folds, open; subsections fold inside their section
    # (the parser above checked the nesting is balanced).
    assert html.count("<details open><summary>") == len(sections) - 1 == html.count("</details>")
    fam = html.index("id='families'")
    first = html.index("id='family-", fam)
    assert html.rfind("</details>", fam, first) == -1, "a family folds inside Families"
    assert "<i>Where the bits go</i>" not in html or "*Where" not in html


def _without_cost(md: str) -> str:
    return re.sub(r"\n## Cost.*?(?=\n## |\Z)", "\n", md, flags=re.S)


@pytest.mark.xdist_group("quick_report")
def test_quick_report_page_is_well_formed(quick_reports):
    html = (quick_reports.here / "index.html").read_text()
    _check_page(html)
    assert "## Cost" in (quick_reports.here / "README.md").read_text()
    # A light page: each figure a file beside it (every one it names exists, is a PNG and
    # is named once), the page itself well under 1.5 MB.
    sources = re.findall(r"<img [^>]*src='([^']+)'", html)
    assert len(sources) >= 10 and len(set(sources)) == len(sources)
    for src in sources:
        assert (quick_reports.here / src).read_bytes().startswith(PNG), src
    assert (quick_reports.here / "index.html").stat().st_size < 1_500_000


@pytest.mark.xdist_group("quick_report")
def test_user_method_appears_in_sweep_report_and_recommendation(quick_reports, capsys):
    spec = "examples.my_solver:solve"
    t = harness.run(
        ["generic"], [*method_names(expensive=False), spec], ["float64"], instances=20, workers=1
    )
    assert spec in set(t.column("method").to_numpy(zero_copy_only=False))
    md = (quick_reports.here / "README.md").read_text()
    assert spec in md
    assert (quick_reports.here / "index.html").exists()
    figures = quick_reports.here / "figures"
    assert any(p.read_bytes().startswith(PNG) for p in figures.glob("*.png"))
    capsys.readouterr()
    assert (
        main(
            [
                "recommend",
                "--stations",
                "0,0,0,4,0,0,0,4,0",
                "--region",
                "0,4,0,4,1,3",
                "--samples",
                "200",
                "--method",
                spec,
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert spec in out and "advice: use" in out


def test_default_method_is_the_committed_reports_general_recommendation():
    import roundoff

    text = (Path(__file__).resolve().parent.parent / "reports" / "README.md").read_text()
    row = next(
        line
        for line in text.splitlines()
        if line.startswith("| float64 | overall (worst regime) |")
    )
    use = row.split("|")[5].strip().strip("*")
    assert roundoff.DEFAULT_METHOD in use.split(" or ")


def test_page_in_a_real_browser_fits_1400px_and_its_contents_links_resolve(small_table, tmp_path):
    from tests.browser import probe_page

    sections = report.build(small_table, FAMILIES, "test")
    html = report.to_html(sections, {"commit": "abc123"})
    (tmp_path / "figures").mkdir()
    for f in (b for s in sections for b in s.blocks if isinstance(b, report.Figure)):
        (tmp_path / "figures" / f.name).write_bytes(f.png)
    found, shot = probe_page(html, tmp_path)
    assert found["viewport"] == 1400
    assert found["page_width"] <= 1400, found
    assert found["wide_tables"] == [] and found["broken_links"] == []
    assert found["links"] >= 5 and found["paragraph_align"] in ("left", "start")
    # Two figures: collinear (judged by status alone) has none, generic one sweep value.
    assert found["figures"] >= 2 and found["images_loaded"]
    assert shot.exists() and shot.read_bytes().startswith(PNG) and shot.stat().st_size > 20000


def test_a_value_listed_as_exceeding_a_limit_reads_above_it():
    from roundoff.analysis.table import fmt_beyond

    assert fmt_beyond(1.047, 1.0, 1) == "1.05"  # not "1.0"
    assert fmt_beyond(10.04, 10.0) == "10.04"  # not "10"
    assert fmt_beyond(12.3, 10.0) == "12.3"
    assert fmt_beyond(24.0, 1.0, 1) == "24.0"
    assert fmt_beyond(0.31, 1.0, 1) == "0.3"  # not above: printed as usual
    assert fmt_beyond(float("inf"), 10.0) == "inf"


def test_a_tie_for_the_worst_family_names_the_family_that_loses_more(monkeypatch):
    """Two families at the same p99 bits lost: the one where the solver loses its cases is
    named, whatever the alphabetical order (it was the alphabetically last)."""
    import roundoff.analysis.multi as am

    acc = [
        {"precision": "float64", "method": "srls", "objective": "squared", "family": f,
         "p99_bits": 53.0, "lost": lost}
        for f, lost in (("m_far_offset", 1.0), ("m_gnss", 1.0), ("m_uwb_room", 0.02))
    ]  # fmt: skip
    monkeypatch.setattr(am, "accuracy", lambda cols: acc)
    monkeypatch.setattr(am, "efficiency", lambda cols, family=None: [])
    (advice,) = am.advise({}, ["float64"])
    (score,) = advice.scores
    assert score.worst_family == "m_far_offset"
    assert score.lost_family == "m_far_offset"
    acc[0]["lost"] = 0.5
    (advice,) = am.advise({}, ["float64"])
    assert advice.scores[0].worst_family == "m_gnss"


@pytest.mark.xdist_group("quick_report")
def test_the_recommendation_prints_the_numbers_that_decide_it(quick_reports):
    """Each Pareto front is printed with its members' p99 bits and operations: cheaper
    members lose more bits (strictly, before rounding to the printed digits), and the
    recommended method is the cheapest listed within 1 bit of the best p99."""
    text = (quick_reports.here / "README.md").read_text(encoding="utf-8")
    section = text.split("## Recommendation", 1)[1].split("\n## ", 1)[0]
    rows = [r for r in section.splitlines() if r.startswith("| float") or r.startswith("| mixed")]
    checked = 0
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        if cells[2].startswith("no method answers"):
            continue
        front = [
            re.fullmatch(r"(\S+) ([0-9.]+|inf) · ([0-9]+)", part.strip())
            for part in cells[7].split(";")
        ]
        assert all(front), cells[7]
        bits = [float(m.group(2)) for m in front]
        ops = [int(m.group(3)) for m in front]
        assert ops == sorted(ops) and all(b0 >= b1 for b0, b1 in itertools.pairwise(bits)), row
        best, limit = map(float, re.fullmatch(r"([0-9.]+) \(limit ([0-9.]+)\)", cells[3]).groups())
        assert limit == pytest.approx(best + 1.0, abs=0.011), row
        within = [m.group(1) for m in front if float(m.group(2)) <= limit + 0.005]
        use = cells[4].strip("*").split(" or ")
        assert within and within[0] in use, row
        assert float(cells[5]) <= limit + 0.005, row
        checked += 1
    assert checked >= 10


@pytest.mark.xdist_group("quick_report")
def test_the_correct_rounding_section_shows_certified_exact_everywhere(quick_reports):
    # Its rule: a case counts where the status is the exact one and, with an answer, all
    # six coordinates are the correctly rounded ones (bits of error 0).
    text = (quick_reports.here / "README.md").read_text(encoding="utf-8")
    section = text.split("## Correct rounding", 1)[1].split("\n## ", 1)[0]
    rows = [r for r in section.splitlines() if r.startswith("| ") and "---" not in r]
    header, body = rows[0], rows[1:]
    col = [c.strip() for c in header.strip("|").split("|")].index("certified exact %")
    cells = [[c.strip() for c in r.strip("|").split("|")] for r in body]
    float_rows = [c for c in cells if c[1] in ("float32", "float64")]
    assert float_rows and all(c[col] == "100.0" for c in float_rows)
    # compensated is not correctly rounded everywhere: the column is not constant.
    comp = [c[col - 1] for c in float_rows]
    assert any(v != "100.0" for v in comp)


def test_exact_answer_counts_status_and_every_coordinate():
    from roundoff.core.solution import Solution

    st = np.array([[[0.0, 0, 0], [4, 0, 0], [0, 4, 0]]] * 4)
    rg = np.sqrt(np.array([[17.0, 17.0, 17.0]] * 4))
    ref = truth.solve(st, rg, dtype="float64")
    up, lo = (a.copy() for a in ref.rounded())
    status = ref.status.copy()
    up[1, 2] = np.nextafter(up[1, 2], np.inf)  # one float off in one coordinate
    status[2] = 1  # the right point, the wrong status
    lo[3] = np.nan  # a lost branch
    f64 = np.dtype("float64")
    sol = Solution(up, lo, status, "x", f64, f64)
    assert metrics.exact_answer(sol, ref).tolist() == [True, False, False, False]


def test_every_legend_is_at_least_8_pt(small_table, monkeypatch):
    """Each figure's legend text is ≥ 8 pt (one was about 5 pt), wherever it is drawn."""
    import os

    import roundoff.report.figures as figures_module
    import roundoff.report.plotting as plotting

    sizes: list[float] = []

    def spy(fig, tight=True):
        # A text's size is set when it is made: read here, the figure needs no rendering.
        legends = [g for g in (*fig.legends, *(ax.get_legend() for ax in fig.axes)) if g]
        sizes.extend(t.get_fontsize() for g in legends for t in g.get_texts())
        plotting.plt_module().close(fig)
        return b""

    monkeypatch.setattr(figures_module, "png", spy)
    monkeypatch.setattr(os, "cpu_count", lambda: 1)  # drawn here, where the spy is
    ops = {m: {"float32": 100.0 + i, "float64": 100.0 + i} for i, m in enumerate(method_names())}
    report.build(small_table, FAMILIES, "test", ops=ops)
    assert len(sizes) >= 10 and min(sizes) >= 8.0, sorted(sizes)[:5]


@pytest.mark.xdist_group("quick_report")
def test_the_findings_come_first_and_repeat_the_recommendations_overall_rows(quick_reports):
    md = (quick_reports.here / "README.md").read_text(encoding="utf-8")
    page = (quick_reports.here / "index.html").read_text(encoding="utf-8")
    # Before the contents and the definitions, on both renderings.
    assert md.index("**Findings**") < md.index("Contents:") < md.index("Metrics (")
    assert page.index("Findings") < page.index("<nav>") < page.index("Metrics (")
    findings = next(line for line in md.splitlines() if line.startswith("**Findings**"))
    section = md.split("## Recommendation", 1)[1].split("\n## ", 1)[0]
    named = 0
    for row in section.splitlines():
        cells = [c.strip() for c in row.strip("|").split("|")]
        if len(cells) > 5 and cells[1] == "overall (worst regime)" and cells[4].startswith("**"):
            assert f"**{cells[0]}**: use {cells[4]} — {cells[5]} bits lost" in findings, row
            named += 1
    assert named == 3  # float32, mixed, float64


@pytest.mark.xdist_group("quick_report")
def test_the_quick_reports_own_page_in_a_real_browser(quick_reports, tmp_path):
    """The page `roundoff report` writes (not a test-built one): within 1400 px, no table
    wider than the column, every contents link resolving, every figure loaded from its
    file, the findings on the first screen."""
    import shutil

    from tests.browser import probe_page

    folder = tmp_path / "rep"
    shutil.copytree(quick_reports.here, folder)
    html = (folder / "index.html").read_text(encoding="utf-8")
    found, shot = probe_page(html, folder)
    assert found["page_width"] <= 1400 and found["wide_tables"] == [], found
    assert found["broken_links"] == [] and found["links"] >= 20
    assert found["figures"] >= 10 and found["images_loaded"]
    assert html.index("Findings") < html.index("<nav>")
    assert shot.read_bytes().startswith(PNG)


def _sweep_cols(e_u: list[float]) -> dict[str, np.ndarray]:
    """One method, one precision, sweep values 1 and 2 (two cases each)."""
    n = len(e_u)
    return {
        "value": np.array([1.0, 1.0, 2.0, 2.0][:n]),
        "precision": np.array(["float64"] * n),
        "method": np.array(["stable"] * n),
        "e_u": np.array(e_u),
        "rho": np.array(e_u),
    }


def test_a_sweep_value_with_no_measured_error_is_a_gap_and_a_status_only_family_no_figure(
    monkeypatch,
):
    """NaN e_u (judged by status alone) is not drawn at the floor as if exact (np.fmax
    did that: the collinear family's figure showed every method at 1e-3); a family with
    no measured error at all has no sweep figure, and its section says why."""
    import roundoff.report.figures as figures_module

    assert figures_module.sweep_figure(_sweep_cols([np.nan] * 4), "f", "p") is None
    drawn: list[np.ndarray] = []

    def spy(fig, tight=True):
        ax = fig.axes[0]
        drawn.extend(np.asarray(line.get_ydata(), dtype=float) for line in ax.get_lines())
        return b"png"

    monkeypatch.setattr(figures_module, "png", spy)
    fig = figures_module.sweep_figure(_sweep_cols([np.nan, np.nan, 3.0, 5.0]), "f", "p")
    assert fig is not None
    median = drawn[0]
    assert np.isnan(median[0]) and median[1] == pytest.approx(4.0)
    assert not figures_module.measured_against_truth(_sweep_cols([np.nan] * 4))
    assert figures_module.measured_against_truth(_sweep_cols([np.nan, np.inf, np.nan, np.nan]))


@pytest.mark.xdist_group("quick_report")
def test_the_collinear_family_says_why_it_has_no_figure(quick_reports):
    from roundoff.report.sections.families import UNMEASURED

    md = (quick_reports.here / "README.md").read_text(encoding="utf-8")
    section = md.split("### Family `collinear`", 1)[1].split("\n### ", 1)[0]
    assert UNMEASURED in section and "figures/collinear.png" not in section
    assert "figures/cap.png" in md
