"""Stopping on a signal: SIGTERM (what Slurm and Kubernetes send before they kill) and
Ctrl-C end a run at its next safe point, after it has saved its state.

:func:`install` sets the handlers (in the main thread).  Outside a
:func:`safe_points` block a signal stops the work at once: SIGINT as
``KeyboardInterrupt``, SIGTERM as :class:`Stopped`.  Inside one, the first signal is only
recorded; the work calls :func:`requested` where stopping loses nothing (between a
training run's iterations), saves, and raises :class:`Stopped`.  A second Ctrl-C there
stops at once, for a user who will not wait; further SIGTERMs are ignored, so a
supervisor that repeats its request cannot cut the checkpoint short.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Stopped(BaseException):
    """The work stopped on ``signum``.  A BaseException, like KeyboardInterrupt, so
    that ``except Exception`` (a study cell recording its failure) lets it through."""

    def __init__(self, signum: int, saved: str = "") -> None:
        super().__init__(signum, saved)
        self.signum, self.saved = signum, saved

    @property
    def exit_code(self) -> int:
        return 128 + self.signum  # as shells report a process a signal ended

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name


_state: dict[str, Any] = {"depth": 0, "requested": None}


def _handle(signum: int, frame: Any) -> None:
    requested = _state["requested"]
    if _state["depth"] and requested is None:
        _state["requested"] = signum
        return
    if _state["depth"] and not (signum == requested == signal.SIGINT):
        return  # already stopping: let the save finish
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Stopped(signum)


def install() -> None:
    """Route SIGINT and SIGTERM through this module (a no-op outside the main thread)."""
    if threading.current_thread() is threading.main_thread():
        for signum in SIGNALS:
            signal.signal(signum, _handle)


@contextmanager
def installed() -> Iterator[None]:
    """:func:`install` for the block only, the handlers before it put back after (a Ray
    worker's own, which it shuts down by)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = {signum: signal.getsignal(signum) for signum in SIGNALS}
    install()
    try:
        yield
    finally:
        for signum, handler in before.items():
            signal.signal(signum, handler)


@contextmanager
def safe_points() -> Iterator[None]:
    """Within: signals are requests that :func:`requested` reports."""
    if _state["depth"] == 0:
        _state["requested"] = None
    _state["depth"] += 1
    try:
        yield
    finally:
        _state["depth"] -= 1
        if _state["depth"] == 0:
            _state["requested"] = None


def requested() -> int | None:
    """The signal that asked for a stop inside the current :func:`safe_points`, if any."""
    return _state["requested"]


def stop_if_requested(saved: str = "") -> None:
    """Raise :class:`Stopped` if a signal asked for a stop (a loop's safe point)."""
    signum = requested()
    if signum is not None:
        raise Stopped(signum, saved)
