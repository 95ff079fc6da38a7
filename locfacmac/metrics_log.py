"""``metrics.csv``: one row per log interval, appended as training goes.

Each row is written and flushed whole.  On resume the file is cut back to the rows the
checkpoint knew about (rewritten atomically), so a killed run continues without
duplicated or half-written rows.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from locfacmac.errors import InvalidInput
from locfacmac.files import write_text

TIMING_COLUMNS = ("wall_s", "env_steps_per_s")  # the columns that differ between identical runs


def format_value(value: Any) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, float):
        return format(value, ".9g")
    return str(value)


def parse_value(text: str) -> int | float | None:
    """The inverse of :func:`format_value` (to its 9 significant digits)."""
    if not text:
        return None
    try:
        return int(text)
    except ValueError:
        return float(text)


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

    def read(self) -> list[dict[str, int | float | None]]:
        """The rows written so far, as numbers (``None`` where a cell is empty)."""
        lines = self.path.read_text().splitlines()[1:]
        return [
            {c: parse_value(v) for c, v in zip(self.columns, line.split(","), strict=True)} for line in lines
        ]

    def append(self, row: Mapping[str, Any]) -> None:
        line = ",".join(format_value(row.get(c)) for c in self.columns)
        with self.path.open("a") as handle:
            handle.write(line + "\n")
        self.rows += 1
