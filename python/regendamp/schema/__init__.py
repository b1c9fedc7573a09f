"""Table schemas: every table regendamp writes (and the frames its API returns), column by
column, with type, unit, meaning and physical range — the one place they are defined.

`TABLES[name].check(df)` verifies a table (columns in order, types, ranges, row count)
before it is written and when it is read back; a table that fails is damaged and is
recomputed, never used. `units(name)` gives a file's units for its manifest, and
`markdown()` renders docs/columns.md (a test fails when the two differ). Units are never
part of a column's name.
"""

from .columns import Bound, Column, Table, compact, plus_minus, range_text
from .docs import MANIFEST_KEYS, markdown
from .tables import (
    CASES,
    CIRCUIT_METRICS,
    CONDITIONS,
    MODES,
    MOVEMENT_METRICS,
    PENDULUM_METRICS,
    REACH_ROW_METRICS,
    STATUS_COUNTS,
    STATUSES,
    TABLE1_METRICS,
    TABLES,
    TIMING_COLUMNS,
    TRIAL_METRICS,
    _nullable,
    table,
    units,
)

__all__ = [
    "CASES",
    "CIRCUIT_METRICS",
    "CONDITIONS",
    "MANIFEST_KEYS",
    "MODES",
    "MOVEMENT_METRICS",
    "PENDULUM_METRICS",
    "REACH_ROW_METRICS",
    "STATUSES",
    "STATUS_COUNTS",
    "TABLE1_METRICS",
    "TABLES",
    "TIMING_COLUMNS",
    "TRIAL_METRICS",
    "Bound",
    "Column",
    "Table",
    "_nullable",
    "compact",
    "markdown",
    "plus_minus",
    "range_text",
    "table",
    "units",
]
