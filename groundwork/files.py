"""Writing output files atomically, so a crash never leaves a half-written result behind."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from groundwork.errors import InvalidInput, WriteFailed

_UMASK = os.umask(0)
os.umask(_UMASK)


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    The rename is atomic on POSIX, so readers see either the old file or the whole
    new one.  On any exception the temporary file is removed and ``path`` is untouched.
    A write the file system refuses (a full disk, a quota, a folder made read-only)
    is raised as :class:`WriteFailed` naming ``path``.
    """
    path = Path(path)
    with refused_writes(path):
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.close(fd)
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; outputs are ordinary files
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except OSError as error:
        Path(tmp).unlink(missing_ok=True)
        raise WriteFailed(path, error) from error
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextmanager
def refused_writes(path: str | Path) -> Iterator[None]:
    """An OSError in the block is :class:`WriteFailed` naming ``path``."""
    try:
        yield
    except OSError as error:
        raise WriteFailed(path, error) from error


def append_line(path: str | Path, line: str) -> None:
    """Append one line to ``path`` (a log that grows as a run goes); a refused write is
    :class:`WriteFailed`.  A line cut short by a full disk is dropped on resume, which
    keeps only the rows its checkpoint counted."""
    with refused_writes(path), open(path, "a") as handle:
        handle.write(line + "\n")


def writable_dir(path: str | Path, flag: str) -> Path:
    """``path`` if it is, or can be made, a folder to write in; else one clear error.

    Checked before any work starts, and nothing is created: the nearest folder that
    exists must be a folder and take a new file (a probe file is made and removed, which
    also catches immutable folders, where permission bits say nothing to root).
    """
    path = Path(path)
    _check_folder(path, f"{flag} {path}")
    return path


def writable_file(path: str | Path, flag: str) -> Path:
    """``path`` if a file can be written there (its folder made as needed); else one clear error."""
    path = Path(path)
    if path.is_dir():
        raise InvalidInput(f"{flag} {path}: is a folder, not a file")
    _check_folder(path.parent, f"{flag} {path}")
    return path


def _check_folder(folder: Path, what: str) -> None:
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise InvalidInput(f"{what}: {existing} exists and is not a folder")
    try:
        fd, probe = tempfile.mkstemp(dir=existing, prefix=".locfac-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as error:
        raise InvalidInput(f"{what}: cannot write in {existing} ({error.strerror})") from None


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)
