"""``metrics.csv``: one row per log interval, appended as training goes.

Each row is written and flushed whole.  On resume the file is cut back to the rows the
checkpoint knew about (rewritten atomically), so a killed run continues without
duplicated or half-written rows.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from groundwork.errors import InvalidInput
from groundwork.files import append_line, write_text
from groundwork.tables import Value, format_value, read_rows

TIMING_COLUMNS = ("wall_s", "env_steps_per_s")  # the columns that differ between identical runs


class MetricsLog:
    def __init__(self, path: str | Path, columns: Sequence[str]) -> None:
        self.path = Path(path)
        self.columns = list(columns)
        self.rows = 0

    def start(self, keep_rows: int = 0) -> None:
        """A new file with only the header and the first ``keep_rows`` rows of the old one."""
        lines = [",".join(self.columns)]
        if keep_rows:
            old = self.path.read_text().splitlines() if self.path.is_file() else []
            if len(old) < keep_rows + 1 or old[0] != lines[0]:
                raise InvalidInput(f"{self.path}: holds fewer rows than its checkpoint; cannot resume")
            lines += old[1 : keep_rows + 1]
        write_text(self.path, "\n".join(lines) + "\n")
        self.rows = keep_rows

    def read(self) -> list[dict[str, Value]]:
        """The rows written so far, as numbers (``None`` where a cell is empty)."""
        return read_rows(self.path)

    def append(self, row: Mapping[str, Any]) -> None:
        append_line(self.path, ",".join(format_value(row.get(c)) for c in self.columns))
        self.rows += 1
