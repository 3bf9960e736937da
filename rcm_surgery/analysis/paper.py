"""The paper's numbers (Sec. 5, Tables I-II) and which of this run's intervals they belong to."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any


@dataclass(frozen=True)
class PaperRow:
    table: str
    row: str
    tool_tip_rmse_mm: float | None = None  # Eq. 15
    rcm_rmse_mm: float | None = None  # Eq. 17
    tool_tip_max_mm: float | None = None  # "around" this value (Sec. 5.2, Fig. 13)
    rcm_max_mm: float | None = None  # "within" this value (Sec. 5.2, Fig. 14)


# Sec. 5.2: "the maximum cartesian position error X_pe is around 2 mm. The RCM constraint error
# is within 6 mm" (first task; "similar results" for the other two).
_TABLE_II_MAX = {"tool_tip_max_mm": 2.0, "rcm_max_mm": 6.0}

# Experiment-name prefix -> the paper's rows, in the order of the experiment file's intervals.
TABLES: dict[str, tuple[PaperRow, ...]] = {
    "experiment1": (
        PaperRow("Table I", "time < 105 s, null-space compliance activated", tool_tip_rmse_mm=1.7),
        PaperRow("Table I", "time > 105 s, null-space compliance deactivated", tool_tip_rmse_mm=1.3),
    ),
    "experiment2": (
        PaperRow("Table II", "task 1", 1.8, 3.8, **_TABLE_II_MAX),
        PaperRow("Table II", "task 2", 1.6, 3.2, **_TABLE_II_MAX),
        PaperRow("Table II", "task 3", 1.8, 3.6, **_TABLE_II_MAX),
    ),
}


def paper_rows(experiment: str | None) -> tuple[PaperRow, ...]:
    """The rows of the paper's table for an experiment name (experiment1*: Table I, experiment2*: Table II)."""
    if experiment is None:
        return ()
    return next((rows for prefix, rows in TABLES.items() if experiment.startswith(prefix)), ())


def paper_row(experiment: str | None, index: int) -> dict[str, Any] | None:
    """The paper's counterpart of the experiment's ``index``-th interval, None if it has none."""
    rows = paper_rows(experiment)
    return asdict(rows[index]) if index < len(rows) else None


def paper_table(experiment: str | None) -> str | None:
    """ "Table I", "Table II" or None."""
    rows = paper_rows(experiment)
    return rows[0].table if rows else None
