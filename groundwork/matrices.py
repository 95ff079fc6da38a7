"""The one check that a user's matrix (xi, an adjacency, an affinity) is square."""

from __future__ import annotations

from typing import Any

import numpy as np

from groundwork.errors import InvalidInput


def square_matrix(value: Any, what: str, error: type[InvalidInput] = InvalidInput) -> np.ndarray:
    """``value`` as a float array ``[N, N]``; otherwise ``error`` naming ``what`` and the shape."""
    a = np.asarray(value, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise error(f"{what} must be square, got shape {list(a.shape)}")
    return a
