"""Print pip's configured package sources as uv options, one per line.

`make` installs with uv (a 58-package environment in ~3 s, against ~24 s for pip here)
but uv does not read pip's configuration: on a machine whose pip looks in local
indexes or folders of wheels, or is capped by a constraints file, uv must be told the
same, or it would resolve other versions than pip. ``--index-strategy
unsafe-best-match`` takes the newest version over all indexes, as pip does.

Run with the venv's Python (``python tools/uv_args.py``); prints nothing pip-specific
when pip has no such settings. No third-party imports: it runs before anything is
installed.
"""

from __future__ import annotations

import os
import subprocess
import sys

#: pip's keys and the uv option each becomes.
OPTIONS = {
    "index-url": "--index-url",
    "extra-index-url": "--extra-index-url",
    "find-links": "--find-links",
    "constraint": "--constraint",
}


def pip_settings() -> list[tuple[str, str]]:
    """(key, value) of every pip setting (any scope, environment included), in pip's order."""
    out = subprocess.run(
        [sys.executable, "-m", "pip", "config", "list"],
        capture_output=True,
        text=True,
        check=False,
    ).stdout
    found = []
    for line in out.splitlines():
        key, sep, value = line.partition("=")
        if sep:
            found.append((key.rsplit(".", 1)[-1], value.strip().strip("'\"")))
    return found


def uv_args(settings: list[tuple[str, str]]) -> list[str]:
    """The uv options that give uv pip's sources (local paths that do not exist dropped:
    pip ignores them with a warning, uv would stop)."""
    args = ["--index-strategy", "unsafe-best-match"]
    seen: set[tuple[str, str]] = set()
    for key, value in settings:
        option = OPTIONS.get(key)
        if option is None:
            continue
        for item in value.split():
            path = item.removeprefix("file://")
            if (path != item or not item.startswith(("http:", "https:"))) and not os.path.exists(
                path
            ):
                continue
            if (option, item) not in seen:
                seen.add((option, item))
                args += [option, item]
    return args


if __name__ == "__main__":
    # Unquoted: make's $(...) splits the words but never removes quotes (a source with
    # whitespace in its path is not supported; pip's own list is space-separated too).
    print(" ".join(uv_args(pip_settings())))
