"""matplotlib underneath the report's figures: the file-only backend, reproducible PNG
bytes, fixed margins and cheap shaded bands (no roundoff knowledge here)."""

from __future__ import annotations

import io
from typing import Any

import numpy as np


def plt_module() -> Any:
    """matplotlib.pyplot with the file-only backend.

    Returns
    -------
    module
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def png(fig: Any, tight: bool = True) -> bytes:
    """The figure as PNG bytes (and closed).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    tight : bool
        Crop to the drawn content (this draws the figure twice); False for a figure
        whose margins are set (:func:`fixed_margins`).

    Returns
    -------
    bytes
    """
    buf = io.BytesIO()
    # A fixed timestamp-free metadata set keeps the bytes identical across runs.
    crop = {"bbox_inches": "tight"} if tight else {}
    fig.savefig(buf, format="png", dpi=90, metadata={"Software": None}, **crop)
    plt_module().close(fig)
    return buf.getvalue()


def band(ax: Any, x: Any, lo: Any, hi: Any, color: str, alpha: float = 0.12) -> None:
    """Shade between ``lo`` and ``hi`` over increasing ``x``, a gap where either is NaN
    (what ``fill_between`` draws, as plain polygons: a fraction of its cost).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    x, lo, hi : ndarray, shape (K,)
    color : str
    alpha : float
    """
    ok = np.isfinite(lo) & np.isfinite(hi)
    # Runs of consecutive finite points, each one polygon (a lone point draws nothing).
    edges = np.flatnonzero(np.diff(np.concatenate(([0], ok.astype(np.int8), [0]))))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        if b - a > 1:
            ax.fill(
                np.concatenate((x[a:b], x[a:b][::-1])),
                np.concatenate((lo[a:b], hi[a:b][::-1])),
                color=color,
                alpha=alpha,
                lw=0,
            )


def fixed_margins(fig: Any, left: float = 0.75, bottom: float = 0.5, top: float = 0.3) -> None:
    """Margins in inches (room for the y label, the x label and the titles), so that the
    figure needs no cropping pass.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    left, bottom, top : float
        Inches.
    """
    w, h = fig.get_size_inches()
    fig.subplots_adjust(
        left=left / w, right=1 - 0.1 / w, bottom=bottom / h, top=1 - top / h, wspace=0.22
    )


def shared_legend(fig: Any, axes: Any, order: Any, ncol: int = 6) -> None:
    """One legend for all panels, below them (not over any panel's data), 8 pt, its
    entries in ``order`` (each label once, from whichever panel drew it).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        With room at the bottom (``subplots_adjust(bottom=...)``).
    axes : sequence of matplotlib.axes.Axes
    order : sequence of str
        The labels, in legend order.
    ncol : int
        Columns at most.
    """
    handles: dict[str, Any] = {}
    for ax in axes:
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, h)
    labels = [m for m in order if m in handles]
    fig.legend(
        [handles[m] for m in labels],
        labels,
        loc="lower center",
        ncol=max(1, min(len(labels), ncol)),
        fontsize=8,
        frameon=False,
    )
