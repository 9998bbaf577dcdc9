"""The report's blocks — text, tables, figures, sections — independent of any format."""

from __future__ import annotations

import re
from dataclasses import dataclass, field


@dataclass
class Table:
    """A table: header and rows of already formatted cells; ``id`` names it in the report
    (``<section builder>-<k>``) and ``command`` regenerates exactly it (both set by
    :func:`roundoff.report.build`)."""

    header: list[str]
    rows: list[list[str]]
    command: str | None = None
    id: str | None = None


@dataclass
class Figure:
    """A PNG figure with its caption; ``name`` is its file name, e.g. ``near_plane.png``;
    ``id`` (``<section builder>-<file stem>``) and ``command`` as for :class:`Table`."""

    name: str
    caption: str
    png: bytes
    command: str | None = None
    id: str | None = None


Block = str | Table | Figure


@dataclass
class Section:
    """A titled list of blocks; level 1 is the report's title, 2 a section, 3 a subsection."""

    title: str
    blocks: list[Block] = field(default_factory=list)
    level: int = 2
    #: Paragraphs shown first, right under the title (before a page's header and
    #: contents): the findings of a report, say.
    lead: list[str] = field(default_factory=list)

    @property
    def anchor(self) -> str:
        """The identifier GitHub gives the heading (:func:`github_slug`), so that the
        Markdown report's contents links work where a forge renders it."""
        return github_slug(self.title) or "section"


def github_slug(title: str) -> str:
    """GitHub's anchor for a Markdown heading: lower case; every character that is not a
    letter, digit, underscore, hyphen or space dropped (apostrophes, parentheses,
    symbols such as ≥ or ×, and the backticks of code spans); each space a hyphen.

    Parameters
    ----------
    title : str
        The heading's text as written.

    Returns
    -------
    str
        Empty for a heading of symbols only.
    """
    return re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")
