"""Drawn figures kept beside a run: a rebuild draws only what changed, and never shows a
figure drawn from other arguments or by other code."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from roundoff.report import drawn
from roundoff.report.blocks import Figure
from roundoff.report.context import Context

CALLS: list[tuple[Any, ...]] = []


def _figure(values: Any, label: str) -> Figure | None:
    CALLS.append((values, label))
    if len(values) < 2:
        return None
    return Figure(f"{label}.png", f"{label}: {float(np.sum(values))}", bytes(values.tobytes()))


def _other(values: Any, label: str) -> Figure | None:
    return _figure(values, label)


def test_a_figure_is_drawn_once_per_arguments_and_code(tmp_path: Path, monkeypatch: Any) -> None:
    ctx = Context({}, {})
    ctx.store = tmp_path / "drawn"
    CALLS.clear()
    a = np.arange(4.0)
    first = ctx.draw(_figure, a, "x")
    again = ctx.draw(_figure, a.copy(), "x")
    assert len(CALLS) == 1 and first == again and isinstance(again, Figure)
    assert ctx.draw(_figure, a[:1], "x") is None and ctx.draw(_figure, a[:1], "x") is None
    assert len(CALLS) == 2  # "drew nothing" is kept too
    # Another argument, another function, other code: drawn again.
    b = a.copy()
    b[3] = np.nextafter(3.0, 4.0)
    ctx.draw(_figure, b, "x")
    ctx.draw(_figure, a, "y")
    ctx.draw(_other, a, "x")
    monkeypatch.setattr(drawn, "code_digest", lambda: "another version")
    ctx.draw(_figure, a, "x")
    assert len(CALLS) == 6
    # Without a store, every call draws.
    ctx.store = None
    ctx.draw(_figure, a, "x")
    assert len(CALLS) == 7


def test_damaged_or_half_written_entries_are_drawn_again(tmp_path: Path) -> None:
    a = np.arange(3.0)
    entry = drawn.key(_figure, (a, "x"))
    assert entry is not None and len(entry) == 64
    fig = _figure(a, "x")
    drawn.save(tmp_path, entry, fig)
    assert drawn.load(tmp_path, entry) == (True, fig)
    (tmp_path / f"{entry}.json").unlink()  # the png alone: written first, not an entry
    assert drawn.load(tmp_path, entry) == (False, None)
    (tmp_path / f"{entry}.json").write_text("{not json")
    assert drawn.load(tmp_path, entry) == (False, None)
    (tmp_path / f"{entry}.json").write_text('{"name": "x.png", "caption": "c"}')
    (tmp_path / f"{entry}.png").unlink()
    assert drawn.load(tmp_path, entry) == (False, None)


def test_arguments_that_do_not_pickle_are_drawn_each_time(tmp_path: Path) -> None:
    ctx = Context({}, {})
    ctx.store = tmp_path
    CALLS.clear()
    values = np.arange(3.0)
    assert drawn.key(_figure, (values, lambda: 0)) is None
    ctx.draw(_figure, values, lambda: 0)  # type: ignore[arg-type]
    ctx.draw(_figure, values, lambda: 0)  # type: ignore[arg-type]
    assert len(CALLS) == 2 and not list(tmp_path.iterdir())


def test_a_whole_build_keeps_only_its_own_entries(tmp_path: Path) -> None:
    a, b = np.arange(3.0), np.arange(4.0)
    ka, kb = drawn.key(_figure, (a, "x")), drawn.key(_figure, (b, "x"))
    assert ka is not None and kb is not None and ka != kb
    drawn.save(tmp_path, ka, _figure(a, "x"))
    drawn.save(tmp_path, kb, _figure(b, "x"))
    (tmp_path / f".{ka}.png.123.tmp").write_bytes(b"left by a killed writer")
    drawn.prune(tmp_path, {ka})
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{ka}.json", f"{ka}.png"]
    assert drawn.load(tmp_path, ka)[0] and not drawn.load(tmp_path, kb)[0]
    drawn.prune(tmp_path / "missing", {ka})  # nothing there: nothing to do
