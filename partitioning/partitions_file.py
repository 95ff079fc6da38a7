"""``partitions.json``: the ranked candidates ``locfac partition`` writes, and the one reader of it.

Layout: ``{"n_agents": N, "kappa": k, "candidates": [{"blocks", "scores", "methods",
"neighbourhoods"}, ...]}``, best first.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from groundwork import jsonfile
from groundwork.files import write_text
from partitioning.errors import PartitionError
from partitioning.partition import Partition

FILE = "partitions.json"


def write_partitions_file(path: str | Path, candidates: Sequence[Any], *, n_agents: int, kappa: int) -> Path:
    """Write ``candidates`` (best first, each with ``to_dict()``) to ``path`` atomically."""
    payload = {"n_agents": int(n_agents), "kappa": kappa, "candidates": [c.to_dict() for c in candidates]}
    return write_text(path, jsonfile.dumps(payload))


def read_partitions(path: str | Path) -> list[Partition]:
    """The candidate partitions of a ``partitions.json``, best first."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
        n_agents, candidates = data["n_agents"], data["candidates"]
        return [Partition(c["blocks"], n_agents) for c in candidates]
    except OSError as error:
        raise PartitionError(f"{path}: cannot read ({error.strerror})") from None
    except (json.JSONDecodeError, KeyError, TypeError) as error:
        raise PartitionError(f"{path}: not a partitions.json ({type(error).__name__}: {error})") from None
