"""Which code a stored measurement belongs to: a hash of every measuring module."""

from __future__ import annotations

from pathlib import Path

#: Modules whose code does not change a measurement (reading and rendering results).
NOT_MEASURING = {
    "analysis",
    "cli",
    "report",
    "cases/strategies",
    "harness/fingerprint.py",
    "harness/fuzz.py",
    "harness/lock.py",
    "harness/pool.py",
    "harness/run.py",
    "harness/store.py",
    "localize/culprits.py",
    "metrics/cost.py",
    "metrics/propagation.py",
    "tracking/verdicts.py",
}
#: Modules only the multi-station measurement uses (roundoff.harness.multi has its own
#: fingerprint over them): a change there leaves the trilateration sweep current.
MULTI_ONLY = {
    "multi",
    "truth/squared.py",
    "truth/intmat.py",
    "truth/range_ls.py",
    "truth/valley.py",
    "truth/cylinder.py",
    "truth/side.py",
    "truth/multistation.py",
    "cases/multistation.py",
    "cases/generators/multi.py",
    "metrics/multistation.py",
    "harness/multi.py",
}
#: Modules only the tracking measurement uses (roundoff.harness.tracking has its own
#: fingerprint): a change there leaves both sweeps current.
TRACKING_ONLY = {
    "tracking",
    "truth/tracking.py",
    "cases/tracks.py",
    "harness/tracking.py",
}


def code_fingerprint(skip: frozenset[str] | set[str] | None = None) -> str:
    """A hash of the source of every module a measurement depends on.

    Blocks written by other code are not current, whatever their configuration
    (no stale numbers); modules that only read or render results are left out.

    Parameters
    ----------
    skip : set of str, optional
        Module paths (or folders) relative to the package left out; default the
        non-measuring ones, :data:`MULTI_ONLY` and :data:`TRACKING_ONLY` (the
        trilateration sweep's hash).

    Returns
    -------
    str
        16 hex digits.
    """
    skip = NOT_MEASURING | MULTI_ONLY | TRACKING_ONLY if skip is None else skip
    import hashlib

    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root)
        prefixes = {"/".join(rel.parts[: i + 1]) for i in range(len(rel.parts))}
        if prefixes & skip:
            continue
        h.update(str(rel).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]
