"""The CSV tables the toolkit writes (``metrics.csv``, ``results.csv``): one way to write a
value and one reader, so a number read back is the number written (to 9 significant digits)."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

Value = int | float | None


def format_value(value: Any) -> str:
    """A cell: empty for None and NaN, floats to 9 significant digits."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, float):
        return format(value, ".9g")
    return str(value)


def parse_value(text: str) -> Value:
    """The inverse of :func:`format_value` for numbers (``None`` for an empty cell)."""
    if not text:
        return None
    try:
        return int(text)
    except ValueError:
        return float(text)


def read_rows(path: str | Path) -> list[dict[str, Value]]:
    """The rows of a numeric table written with :func:`format_value`, as numbers.
    A missing file or a header alone gives no rows."""
    path = Path(path)
    if not path.is_file():
        return []
    with path.open(newline="") as handle:
        return [{k: parse_value(v) for k, v in row.items()} for row in csv.DictReader(handle)]


def csv_text(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> str:
    """``rows`` as CSV text under ``columns``, each value written by :func:`format_value`."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, list(columns), lineterminator="\n", extrasaction="ignore")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: format_value(row.get(k)) for k in columns})
    return buffer.getvalue()
