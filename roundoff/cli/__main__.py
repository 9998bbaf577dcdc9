"""``python -m roundoff.cli``: the ``roundoff`` command."""

from roundoff.cli import main

raise SystemExit(main())
