"""Strict JSON for every file the toolkit writes: a NaN or infinity (an undefined score, a
metric with nothing to measure) becomes ``null``, which every JSON reader accepts; Python's
default ``NaN`` token is not JSON and strict readers reject it."""

from __future__ import annotations

import json
import math
from typing import Any


def finite_or_null(value: Any) -> Any:
    """``value`` with every non-finite float inside it replaced by None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: finite_or_null(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_null(v) for v in value]
    return value


def dumps(value: Any, indent: int | None = 1) -> str:
    """Strict JSON text of ``value``: non-finite numbers as ``null``."""
    return json.dumps(finite_or_null(value), indent=indent, allow_nan=False)
