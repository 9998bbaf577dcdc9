"""Figures kept beside a stored run: a report rebuilt from it (``--from``, ``--only``)
draws again only a figure whose arguments or code changed.

A figure is a function of its arguments (the columns it reads) and of the code that
draws it: each is filed under a SHA-256 of both — the drawing function's name, its
pickled arguments, every source file of the package, and the numpy and matplotlib
versions — as ``<key>.png`` with ``<key>.json`` (name and caption; written last, so a
half-written entry is never read). Anything the key cannot be made of (an argument that
does not pickle) is simply drawn. Drawing was a third of a quick report's time, and all
of a rebuilt figure's.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any

from roundoff.report.blocks import Figure

#: Filed as ``<key>.json`` for a function that drew nothing (too few points).
_NOTHING = {"nothing": True}


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """SHA-256 of every ``.py`` file of the package and of numpy's and matplotlib's
    versions: any edit of the code draws every figure again.

    Returns
    -------
    str
        64 hex digits.
    """
    import matplotlib
    import numpy as np

    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256(f"{np.__version__} {matplotlib.__version__}".encode())
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def key(fn: Callable[..., Any], args: tuple[Any, ...]) -> str | None:
    """The entry of ``fn(*args)`` (None where the arguments do not pickle).

    Parameters
    ----------
    fn : callable
        A module-level drawing function.
    args : tuple
        Its arguments.

    Returns
    -------
    str or None
        64 hex digits.
    """
    try:
        blob = pickle.dumps(args, protocol=5)
    except (pickle.PicklingError, TypeError, AttributeError):
        return None
    h = hashlib.sha256(code_digest().encode())
    h.update(f"{fn.__module__}.{fn.__qualname__}".encode())
    h.update(blob)
    return h.hexdigest()


def load(folder: Path, entry: str) -> tuple[bool, Figure | None]:
    """The figure filed under ``entry``, if there is one.

    Parameters
    ----------
    folder : Path
    entry : str
        From :func:`key`.

    Returns
    -------
    found : bool
    figure : Figure or None
        None where nothing was filed, or where the function drew nothing.
    """
    try:
        meta = json.loads((folder / f"{entry}.json").read_text(encoding="utf-8"))
        if meta == _NOTHING:
            return True, None
        return True, Figure(meta["name"], meta["caption"], (folder / f"{entry}.png").read_bytes())
    except (OSError, ValueError, KeyError, TypeError):
        return False, None


def save(folder: Path, entry: str, fig: Figure | None) -> None:
    """File ``fig`` under ``entry`` (a folder that cannot be written is passed over).

    Parameters
    ----------
    folder : Path
    entry : str
    fig : Figure or None
    """
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if fig is not None:
            _replace(folder / f"{entry}.png", fig.png)
        meta = _NOTHING if fig is None else {"name": fig.name, "caption": fig.caption}
        _replace(folder / f"{entry}.json", json.dumps(meta).encode())
    except OSError:
        pass


def prune(folder: Path, kept: set[str]) -> None:
    """Remove every entry of ``folder`` but ``kept`` (a whole report's keys: what earlier
    versions of the code or of the run drew is not kept beyond the next whole build).

    Parameters
    ----------
    folder : Path
    kept : set of str
        Keys (:func:`key`) to keep.
    """
    try:
        paths = list(folder.iterdir())
    except OSError:
        return
    for path in paths:
        if path.suffix in (".png", ".json", ".tmp") and path.name.split(".")[0] not in kept:
            with contextlib.suppress(OSError):
                path.unlink()


def _replace(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)
