"""Running the instrument: plan a sweep, measure its blocks, keep them on disk, search for
worst cases. ``schema`` (the results table), ``measure`` (a batch against the truth),
``store`` (blocks, manifest, lock), ``run`` (plan and run a sweep), ``fuzz`` (worst-case
search and its file format)."""

from roundoff.core.dtypes import PRECISIONS
from roundoff.harness.fingerprint import code_fingerprint
from roundoff.harness.measure import Task, measure_batch, measure_block, measure_costs
from roundoff.harness.run import plan, run, warm_pool
from roundoff.harness.schema import (
    COLUMNS,
    LOCALIZED_SCHEMA,
    SCHEMA,
    WHERE_COLUMNS,
    WHERE_FIELDS,
    Column,
    Measured,
    row_values,
    to_table,
)

__all__ = [
    "COLUMNS",
    "LOCALIZED_SCHEMA",
    "PRECISIONS",
    "SCHEMA",
    "WHERE_COLUMNS",
    "WHERE_FIELDS",
    "Column",
    "Measured",
    "Task",
    "code_fingerprint",
    "measure_batch",
    "measure_block",
    "measure_costs",
    "plan",
    "row_values",
    "run",
    "to_table",
    "warm_pool",
]
