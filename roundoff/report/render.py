"""Markdown and HTML renderings of a list of sections (pure: returns text)."""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Mapping, Sequence

from roundoff.report.blocks import Block, Figure, Section, Table


def _unique_anchors(sections: Sequence[Section]) -> list[str]:
    """Each heading's anchor; a repeated one numbered as GitHub does (-1, -2, …)."""
    seen: dict[str, int] = {}
    out = []
    for s in sections:
        a = s.anchor
        out.append(a if a not in seen else f"{a}-{seen[a]}")
        seen[a] = seen.get(a, 0) + 1
    return out


#: Blocks cite the project's documentation as ``[text](docs:page.md#anchor)``; the
#: renderers turn ``docs:`` into the path from the report's folder to ``docs/``.
DOCS = "docs:"
_LINK = re.compile(r"\[([^\]\[]+)\]\(([^)\s]+)\)")


def _docs_links(text: str, docs_root: str) -> str:
    return text.replace("](" + DOCS, f"]({docs_root.rstrip('/')}/")


def to_markdown(
    sections: Sequence[Section], figure_dir: str = "figures", docs_root: str = "../docs"
) -> str:
    """The report as Markdown.

    Parameters
    ----------
    sections : sequence of Section
    figure_dir : str
        Where the figures' PNG files are referenced.
    docs_root : str
        The path from the report's folder to the project's ``docs/`` (for its citations).

    Returns
    -------
    str
    """
    return _docs_links(_markdown(sections, figure_dir), docs_root)


def _markdown(sections: Sequence[Section], figure_dir: str) -> str:
    out: list[str] = []
    anchors = _unique_anchors(sections)
    for i, sec in enumerate(sections):
        out += ["#" * sec.level + " " + sec.title, ""]
        for lead in sec.lead:
            out += [lead, ""]
        if i == 0 and len(sections) > 1:
            out += ["Contents:", ""]
            for s, a in zip(sections[1:], anchors[1:], strict=True):
                out.append("  " * (s.level - 2) + f"- [{s.title.replace('`', '')}](#{a})")
            out.append("")
        for b in sec.blocks:
            out += _block_lines(b, figure_dir)
            out.append("")
    return "\n".join(out)


def _block_lines(b: Block, figure_dir: str) -> list[str]:
    if isinstance(b, str):
        return [b]
    if isinstance(b, Table):
        out = ["| " + " | ".join(b.header) + " |", "|" + "---|" * len(b.header)]
        out += ["| " + " | ".join(r) + " |" for r in b.rows]
    else:
        out = [f"![{b.caption}]({figure_dir}/{b.name})", "", f"*{b.caption}*"]
    return out + (["", f"Reproduce: `{b.command}`"] if b.command else [])


def block_markdown(block: Block, figure_dir: str = "figures", docs_root: str = "../docs") -> str:
    """One block as :func:`to_markdown` writes it in the report (a table with its
    Reproduce line, say): what ``roundoff report --only`` prints.

    Parameters
    ----------
    block : str, Table or Figure
    figure_dir, docs_root : str
        As for :func:`to_markdown`.

    Returns
    -------
    str
    """
    return _docs_links("\n".join(_block_lines(block, figure_dir)), docs_root)


def inline(text: str, docs_root: str = "../docs") -> str:
    """HTML of a line of the Markdown subset the blocks use: `code`, **bold**, *italic*,
    [links](target).

    Parameters
    ----------
    text : str
    docs_root : str
        Where ``docs:`` link targets point (see :func:`to_markdown`).

    Returns
    -------
    str
        Escaped HTML.
    """
    t = html.escape(_docs_links(text, docs_root))
    parts = t.split("`")
    t = "".join(f"<code>{p}</code>" if i % 2 else _emph(p) for i, p in enumerate(parts))
    return _LINK.sub(lambda m: f"<a href='{m[2]}'>{m[1]}</a>", t)


_BOLD = re.compile(r"\*\*(?=\S)(.+?)(?<=\S)\*\*")
# A single star opens emphasis only at a word's start and closes at a word's end, so the
# star of p* (the exact solution) or of a product stays a star.
_ITALIC = re.compile(r"(?<![\w*])\*(?=[^\s*])(.+?)(?<=[^\s*])\*(?![\w*])")


def _emph(t: str) -> str:
    return _ITALIC.sub(r"<i>\1</i>", _BOLD.sub(r"<b>\1</b>", t))


_STYLE = (
    "body{font-family:system-ui,sans-serif;max-width:1320px;margin:auto;padding:1em 2em;"
    "line-height:1.45;text-align:left;color:#222}"
    "header{border-bottom:1px solid #ccc;margin-bottom:1em}.lead{font-size:17px}"
    "header dl{display:grid;grid-template-columns:max-content auto;gap:0 1em;font-size:13px}"
    "nav{background:#f6f6f6;padding:0.5em 1em;border-radius:4px;font-size:14px}"
    "nav ul{margin:0.2em 0;padding-left:1.2em}"
    ".scroll{max-width:100%;overflow-x:auto;margin:0.5em 0}"
    "table{border-collapse:collapse;font-size:12px}"
    "td,th{border:1px solid #ccc;padding:2px 6px;text-align:left;white-space:nowrap}"
    "th{background:#eee;position:sticky;top:0}"
    "figure{margin:1em 0}img{max-width:100%;height:auto}"
    "figcaption{font-size:13px;color:#444}"
    "summary{cursor:pointer}summary>h2,summary>h3,summary>h4{display:inline-block;margin:0.6em 0}"
    ".repro{font-size:12px;color:#555}code{font-size:12px}"
)


def _png_size(png: bytes) -> tuple[int, int]:
    """(width, height) in pixels from a PNG's header (so the page lays out before the
    figures load)."""
    if png[:8] != b"\x89PNG\r\n\x1a\n" or len(png) < 24:
        return (0, 0)
    return int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")


def to_html(
    sections: Sequence[Section],
    meta: Mapping[str, str] | None = None,
    docs_root: str = "../docs",
    figure_dir: str | None = "figures",
) -> str:
    """The report as one static HTML page.

    A header with ``meta``, a table of contents, sections with anchors (each folds, open
    by default), scrollable tables, captioned figures and the command that reproduces
    each table and figure.
    The figures are files beside the page (``figure_dir/<name>``, as the Markdown links
    them: the page stays light), or embedded as data URIs with ``figure_dir=None``
    (one self-contained file).

    It is long because it writes the page in document order; each part is a few
    lines of markup.

    Parameters
    ----------
    sections : sequence of Section
    meta : mapping of str to str, optional
    docs_root : str
        Where ``docs:`` citations point (see :func:`to_markdown`).
    figure_dir : str or None
        The figures' folder relative to the page; None to embed them.

    Returns
    -------
    str
    """
    anchors = _unique_anchors(sections)
    body: list[str] = []
    if sections:
        body.append(f"<header><h1 id='{anchors[0]}'>{inline(sections[0].title)}</h1>")
        body += [f"<p class='lead'>{inline(p, docs_root)}</p>" for p in sections[0].lead]
        if meta:
            rows = "".join(
                f"<dt>{html.escape(k)}</dt><dd>{inline(v)}</dd>" for k, v in meta.items()
            )
            body.append(f"<dl>{rows}</dl>")
        body.append("</header>")
        items: list[str] = []
        depth = 2
        for s, a in zip(sections[1:], anchors[1:], strict=True):
            while s.level > depth:
                items.append("<ul>")
                depth += 1
            while s.level < depth:
                items.append("</ul>")
                depth -= 1
            items.append(f"<li><a href='#{a}'>{inline(s.title)}</a></li>")
        items += ["</ul>"] * (depth - 2)
        body.append("<nav><b>Contents</b><ul>" + "".join(items) + "</ul></nav>")
    # Every section below the title folds (a <details> open by default, its heading the
    # summary): a reader closes what they have read; subsections fold inside theirs.
    folds: list[int] = []
    for i, (sec, a) in enumerate(zip(sections, anchors, strict=True)):
        if i > 0:
            while folds and folds[-1] >= sec.level:
                body.append("</details>")
                folds.pop()
            folds.append(sec.level)
            body.append(
                f"<details open><summary><h{sec.level} id='{a}'>{inline(sec.title)}"
                f"</h{sec.level}></summary>"
            )
            body += [f"<p class='lead'>{inline(p, docs_root)}</p>" for p in sec.lead]
        for b in sec.blocks:
            if isinstance(b, Table):
                head = "".join(f"<th>{inline(h)}</th>" for h in b.header)
                rows = "".join(
                    "<tr>" + "".join(f"<td>{inline(c)}</td>" for c in r) + "</tr>" for r in b.rows
                )
                body.append(
                    f"<div class='scroll'><table><thead><tr>{head}</tr></thead>"
                    f"<tbody>{rows}</tbody></table></div>"
                )
                if b.command:
                    body.append(f"<p class='repro'>Reproduce: {inline('`' + b.command + '`')}</p>")
            elif isinstance(b, Figure):
                w, h = _png_size(b.png)
                size = f" width='{w}' height='{h}'" if w and h else ""
                src = (
                    "data:image/png;base64," + base64.b64encode(b.png).decode("ascii")
                    if figure_dir is None
                    else html.escape(f"{figure_dir}/{b.name}", quote=True)
                )
                repro = (
                    f"<br><span class='repro'>Reproduce: {inline('`' + b.command + '`')}</span>"
                    if b.command
                    else ""
                )
                body.append(
                    f"<figure><img alt='{html.escape(b.caption, quote=True)}' "
                    f"src='{src}'{size}><figcaption>"
                    f"{inline(b.caption)}{repro}</figcaption></figure>"
                )
            elif b.startswith("- "):
                lis = "".join(f"<li>{inline(line[2:])}</li>" for line in b.splitlines())
                body.append(f"<ul>{lis}</ul>")
            else:
                body.append(f"<p>{inline(b, docs_root)}</p>")
    body += ["</details>"] * len(folds)
    title = html.escape(sections[0].title if sections else "report")
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>{title}</title><style>{_STYLE}</style></head><body>"
        + "".join(body)
        + "</body></html>\n"
    )
