"""Whether a family of index sets covers ``0..n-1`` exactly once (partitions, reward groups)."""

from __future__ import annotations

from collections.abc import Sequence


def cover_problems(blocks: Sequence[Sequence[int]], n: int) -> tuple[list[int], list[int], list[int]]:
    """What keeps ``blocks`` from being a partition of ``0..n-1``: agents in more than one
    block, agents outside ``0..n-1`` and agents in no block (each sorted)."""
    members = [a for block in blocks for a in block]
    seen: set[int] = set()
    repeated = sorted({a for a in members if a in seen or seen.add(a)})
    unknown = sorted({a for a in members if not 0 <= a < n})
    missing = sorted(set(range(n)) - seen)
    return repeated, unknown, missing
