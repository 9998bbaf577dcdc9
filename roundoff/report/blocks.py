"""The report's blocks — text, tables, figures, sections — independent of any format."""

from __future__ import annotations

import re
from dataclasses import dataclass, field


@dataclass
class Table:
    """A table: header and rows of already formatted cells; ``command`` reproduces it."""

    header: list[str]
    rows: list[list[str]]
    command: str | None = None


@dataclass
class Figure:
    """A PNG figure with its caption; ``name`` is its file name, e.g. ``near_plane.png``."""

    name: str
    caption: str
    png: bytes
    command: str | None = None


Block = str | Table | Figure


@dataclass
class Section:
    """A titled list of blocks; level 1 is the report's title, 2 a section, 3 a subsection."""

    title: str
    blocks: list[Block] = field(default_factory=list)
    level: int = 2

    @property
    def anchor(self) -> str:
        """A stable identifier for links (lower case, words joined by dashes)."""
        words = re.sub(r"[^0-9a-z]+", "-", self.title.lower().replace("`", ""))
        return words.strip("-") or "section"
