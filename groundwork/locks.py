"""One writer per output folder: an exclusive ``flock`` on a lock file inside it.

The kernel drops the lock when its process ends, however it ends, so a killed run
leaves no stale lock: the file stays, with the last holder's pid in it, and the next
writer simply takes it.  The file is never removed while the folder is in use, since
removing it would let a second writer lock a new file beside a first writer's old one.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from groundwork.errors import InvalidInput
from groundwork.files import refused_writes, writable_dir

LOCK = ".locfac.lock"


@contextmanager
def exclusive_folder(path: str | Path, flag: str = "--out") -> Iterator[Path]:
    """Hold ``path`` (made as needed) for this process alone while the block runs.

    Another process holding it is one line naming its pid (:class:`InvalidInput`), and
    nothing is written.  Folders this call made are removed again when the block fails
    before anything but the lock file was written in them (bad input found late leaves
    nothing behind)."""
    path = writable_dir(path, flag)
    made = _missing_parents(path)
    with refused_writes(path / LOCK):
        path.mkdir(parents=True, exist_ok=True)
        handle = open(path / LOCK, "a+")
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "unknown"
            raise InvalidInput(
                f"{flag} {path} is being written by another locfac process (pid {holder}); wait for it "
                f"to end, or stop it, or choose another {flag}"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        try:
            yield path
        except BaseException:
            if made and _only_the_lock(path):
                (path / LOCK).unlink(missing_ok=True)
                _remove_empty(made)
            raise
    finally:
        handle.close()  # releases the lock


def _missing_parents(path: Path) -> list[Path]:
    """``path`` and its ancestors that do not exist yet, deepest first."""
    missing = []
    while not path.exists() and path != path.parent:
        missing.append(path)
        path = path.parent
    return missing


def _remove_empty(made: list[Path]) -> None:
    """Remove ``made`` (deepest first) while each is empty: a folder this call made may
    since hold another process's work (a study's cells share their parents)."""
    for folder in made:
        try:
            folder.rmdir()
        except OSError:
            return


def _only_the_lock(path: Path) -> bool:
    return [p.name for p in path.iterdir()] == [LOCK]
