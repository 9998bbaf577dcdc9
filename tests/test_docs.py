"""The project documents itself: every citation of docs/ resolves (page and section), no
citation points outside the project, the report links to the docs, and every code block
of the README is run (Python) or checked against the command's grammar (shell)."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"

#: A citation of a documentation page in code, docstrings, README or the report.
CITATION = re.compile(r"docs/([A-Za-z0-9_.-]+\.md)(#[A-Za-z0-9_-]+)?")
#: A Markdown link inside a docs page: [text](page.md#anchor).
LOCAL_LINK = re.compile(r"\]\(([A-Za-z0-9_.-]+\.md)(#[A-Za-z0-9_-]+)?\)")


def github_slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped (hyphens and
    underscores kept), spaces to hyphens."""
    text = heading.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(page: Path) -> set[str]:
    out: set[str] = set()
    fenced = False
    for line in page.read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            fenced = not fenced
        if not fenced and line.startswith("#"):
            out.add(github_slug(line.lstrip("#")))
    return out


def _resolves(page: str, anchor: str | None) -> bool:
    path = DOCS / page
    return path.is_file() and (anchor is None or anchor.lstrip("#") in anchors(path))


def test_github_slug_rule():
    assert github_slug("Formula (12) and the branch order") == "formula-12-and-the-branch-order"
    assert github_slug("Manolakis' matrix form") == "manolakis-matrix-form"
    assert github_slug("The `eigen_solver` here") == "the-eigen_solver-here"


def _sources() -> list[Path]:
    files = sorted((ROOT / "roundoff").rglob("*.py")) + [ROOT / "README.md"]
    return files + sorted(DOCS.glob("*.md")) + [ROOT / "reports" / "README.md"]


def test_every_citation_of_the_docs_resolves_to_a_page_and_section():
    bad, count = [], 0
    for path in _sources():
        text = path.read_text(encoding="utf-8")
        for m in CITATION.finditer(text):
            count += 1
            if not _resolves(m[1], m[2]):
                bad.append(f"{path.relative_to(ROOT)}: docs/{m[1]}{m[2] or ''}")
        if path.parent == DOCS:
            for m in LOCAL_LINK.finditer(text):
                count += 1
                if not _resolves(m[1], m[2]):
                    bad.append(f"{path.relative_to(ROOT)}: {m[1]}{m[2] or ''}")
    assert count > 40
    assert bad == []


def test_no_citation_points_outside_the_project():
    for path in _sources():
        text = path.read_text(encoding="utf-8")
        assert "DESIGN §" not in text and "DESIGN.md" not in text, path


def test_the_docs_cover_what_the_report_and_the_issue_name():
    pages = {p.name for p in DOCS.glob("*.md")}
    assert {
        "methods.md",
        "truth.md",
        "metrics.md",
        "statuses.md",
        "failure-rule.md",
        "multistation.md",
    } <= pages
    index = (DOCS / "README.md").read_text(encoding="utf-8")
    assert all(f"({p})" in index for p in pages - {"README.md"})
    metrics = anchors(DOCS / "metrics.md")
    assert {"error-in-units-and-bits-lost", "condition-number-and-stability-ratio"} <= metrics
    assert "the-band" in anchors(DOCS / "failure-rule.md")
    assert "cramer-rao-bound" in anchors(DOCS / "multistation.md")


def test_a_broken_citation_is_caught(tmp_path):
    assert not _resolves("metrics.md", "#no-such-section")
    assert not _resolves("nowhere.md", None)
    assert _resolves("metrics.md", "#precisions")


@pytest.mark.xdist_group("quick_report")
def test_the_report_links_to_the_docs_and_the_links_resolve(quick_reports):
    for name in ("README.md", "index.html"):
        text = (quick_reports.here / name).read_text(encoding="utf-8")
        targets = re.findall(r"(?:\]\(|href=')([^)'#\s]*docs/[A-Za-z0-9_.-]+\.md)(#[\w-]+)?", text)
        assert len(targets) >= 4, name
        for target, anchor in targets:
            page = (quick_reports.here / target).resolve()
            assert page.is_file(), target
            assert not anchor or anchor[1:] in anchors(page), (target, anchor)


# --- the README's code blocks ---


def _blocks(language: str) -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.findall(rf"```{language}\n(.*?)```", text, flags=re.S)


def test_the_readme_has_python_and_shell_blocks():
    assert len(_blocks("python")) >= 4 and len(_blocks("sh")) >= 2


@pytest.mark.parametrize("index", range(len(_blocks("python"))))
def test_every_readme_python_block_runs(index, tmp_path):
    code = _blocks("python")[index]
    done = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-3000:]


def _shell_commands() -> list[str]:
    out = []
    for block in _blocks("sh"):
        for line in block.splitlines():
            line = line.split("#", 1)[0].strip()
            if line:
                out.append(line)
    return out


@pytest.mark.parametrize("line", _shell_commands())
def test_every_readme_shell_command_is_valid(line):
    words = shlex.split(line)
    if words[0] == "make":
        targets = re.findall(r"^([a-z]+):", (ROOT / "Makefile").read_text(), flags=re.M)
        assert all(w in targets for w in words[1:]), line
        return
    assert words[0].endswith("roundoff"), line
    from roundoff.cli.parser import build_parser, join_values

    args = build_parser().parse_args(join_values(words[1:]))
    assert callable(args.func)
    # A user's solver named there must be importable from the checkout.
    for w in words:
        if ":" in w and "." in w.split(":")[0]:
            module = w.split(":")[0]
            assert (ROOT / (module.replace(".", "/") + ".py")).is_file(), w


def _github_anchors(text: str) -> set[str]:
    """Every heading's anchor as GitHub makes it, repeats numbered -1, -2, …"""
    seen: dict[str, int] = {}
    out: set[str] = set()
    fenced = False
    for line in text.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        if not fenced and re.match(r"#{1,6} ", line):
            a = github_slug(line.lstrip("#"))
            out.add(a if a not in seen else f"{a}-{seen[a]}")
            seen[a] = seen.get(a, 0) + 1
    return out


def test_the_markdown_reports_contents_links_follow_githubs_heading_rule():
    """reports/README.md read on a forge: every in-page link lands on a heading (GitHub
    drops apostrophes and symbols, keeps underscores and letters such as κ)."""
    for page in (ROOT / "reports" / "README.md", ROOT / "reports" / "errors" / "README.md"):
        if not page.is_file():
            continue
        text = page.read_text(encoding="utf-8")
        links = re.findall(r"\]\(#([^)\s]+)\)", text)
        assert links, page
        known = _github_anchors(text)
        assert [a for a in links if a not in known] == [], page
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    report = (ROOT / "reports" / "README.md").read_text(encoding="utf-8")
    for anchor in re.findall(r"\(reports/README\.md#([^)\s]+)\)", readme):
        assert anchor in _github_anchors(report), anchor


def test_the_report_slug_is_githubs():
    from roundoff.report.blocks import github_slug as report_slug

    for title in ("The paper's claims, measured", "n ≥ 4: κ, ρ", "`lsq` on m_uwb_room", "a  b"):
        assert report_slug(title) == github_slug(title)
    assert report_slug("The paper's claims, measured") == "the-papers-claims-measured"
