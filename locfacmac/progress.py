"""Progress reporting for long work: a bar on a terminal, plain periodic lines elsewhere."""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator
from typing import TypeVar

from tqdm import tqdm

T = TypeVar("T")


def progress(items: Iterable[T], desc: str, enabled: bool = True, total: int | None = None) -> Iterator[T]:
    """Iterate ``items`` with a tqdm bar on stderr when it is a terminal.

    Off a terminal (CI, log files) tqdm is asked for sparse updates instead of a
    redrawn bar, so logs stay readable.
    """
    if not enabled:
        yield from items
        return
    tty = sys.stderr.isatty()
    yield from tqdm(
        items,
        desc=desc,
        total=total,
        file=sys.stderr,
        dynamic_ncols=tty,
        mininterval=0.2 if tty else 30.0,
        leave=tty,
        disable=None if tty else False,
    )
