"""Progress reporting for long work: a bar on a terminal, plain periodic lines elsewhere."""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable, Iterator
from typing import TypeVar

from tqdm import tqdm

T = TypeVar("T")


class LineProgress:
    """The part of tqdm's interface the project uses, printing one plain line per
    ``interval`` seconds (and one at the end): what a log file should hold."""

    def __init__(self, total: int | None, desc: str, unit: str, interval: float = 30.0) -> None:
        self.total, self.desc, self.unit, self.interval = total, desc, unit, interval
        self.n = 0
        self.postfix = ""
        self.start = self.last = time.monotonic()

    def update(self, n: int = 1) -> None:
        self.n += n
        if time.monotonic() - self.last >= self.interval:
            self._print()

    def set_postfix(self, **values: object) -> None:
        self.postfix = ", ".join(f"{k}={v}" for k, v in values.items())

    def close(self) -> None:
        self._print()

    def _print(self) -> None:
        self.last = time.monotonic()
        elapsed = self.last - self.start
        done = f"{self.n}/{self.total} ({100 * self.n / self.total:.0f}%)" if self.total else f"{self.n}"
        rate = self.n / elapsed if elapsed > 0 else 0.0
        extra = f", {self.postfix}" if self.postfix else ""
        print(
            f"{self.desc}: {done}, {rate:,.0f} {self.unit}/s, {elapsed:.0f} s{extra}",
            file=sys.stderr,
            flush=True,
        )

    def __enter__(self) -> LineProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def progress_bar(total: int | None, desc: str, enabled: bool = True, unit: str = "it") -> tqdm | LineProgress:
    """A tqdm bar on stderr when it is a terminal; plain periodic lines when it is not."""
    if enabled and not sys.stderr.isatty():
        return LineProgress(total, desc, unit)
    return tqdm(
        total=total,
        desc=desc,
        unit=unit,
        file=sys.stderr,
        dynamic_ncols=True,
        mininterval=0.2,
        disable=not enabled,
    )


def progress(items: Iterable[T], desc: str, enabled: bool = True, total: int | None = None) -> Iterator[T]:
    """Iterate ``items`` with :func:`progress_bar`."""
    if not enabled:
        yield from items
        return
    if total is None and hasattr(items, "__len__"):
        total = len(items)  # type: ignore[arg-type]
    with progress_bar(total, desc) as bar:
        for item in items:
            yield item
            bar.update(1)
