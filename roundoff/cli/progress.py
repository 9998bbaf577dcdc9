"""Progress bars and notices on stderr (tqdm): the only place long work is shown."""

from __future__ import annotations

import sys
from typing import Any, TextIO


class ProgressBar:
    """Progress of one phase on stderr (tqdm): ``bar(done, total)`` as the work advances."""

    def __init__(self, label: str, unit: str = "cases", stream: TextIO | None = None) -> None:
        self.label = label
        self.unit = unit
        self.stream = stream or sys.stderr
        self.bar: Any = None

    def __call__(self, done: int, total: int) -> None:
        from tqdm import tqdm

        if self.bar is None:
            # Cases already on disk (resume) start the bar, not its rate.
            self.bar = tqdm(
                total=total,
                initial=done,
                desc=self.label,
                unit=f" {self.unit}",
                file=self.stream,
                dynamic_ncols=True,
                mininterval=0.25,
            )
        self.bar.update(done - self.bar.n)
        if done >= total:
            self.bar.close()


def close_bars() -> None:
    """Close open progress bars, so that an error or interruption is the last line."""
    from tqdm import tqdm

    for bar in list(getattr(tqdm, "_instances", ())):
        bar.close()


def notice(text: str) -> None:
    """A one-line notice on stderr, prefixed ``roundoff:``.

    Parameters
    ----------
    text : str
    """
    sys.stderr.write(f"roundoff: {text}\n")
