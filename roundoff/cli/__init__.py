"""The ``roundoff`` command: the only place that parses arguments, prints or writes files.

``parser`` (the grammar), ``values`` (argument values and input files),
``progress`` (bars on stderr), ``sweeps`` and ``single`` (the verbs).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from roundoff.cases import FamilyError
from roundoff.cli.parser import build_parser, join_values
from roundoff.cli.progress import close_bars
from roundoff.cli.values import UsageError

#: Exceptions that are the user's mistakes or the data's, answered in one line.
_ANSWERED = (
    UsageError,
    FamilyError,
    ValueError,
    TypeError,
    OSError,
    KeyError,
)


def main(argv: Sequence[str] | None = None) -> int:
    """The ``roundoff`` command.

    Every mistake is one line on stderr: exit status 2 for the command line, 1 for
    data and files; ``--debug`` (anywhere) shows the traceback instead. Ctrl-C
    closes the progress bars and exits 130 with the command that resumes.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status.
    """
    raw = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in raw
    raw = [a for a in raw if a != "--debug"]
    parser = build_parser()
    args = parser.parse_args(join_values(raw))
    prog = f"roundoff {args.command}"
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        close_bars()
        hint = ""
        if args.command in ("sweep", "report"):
            hint = "; measured blocks are kept: run the same command again" + (
                " with --resume" if args.command == "sweep" else ""
            )
        sys.stderr.write(f"\n{prog}: interrupted{hint}\n")
        return 130
    except _ANSWERED as exc:
        close_bars()
        if debug:
            raise
        code = 2 if isinstance(exc, UsageError) else 1
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        sys.stderr.write(f"{prog}: {text}\n")
        return code
