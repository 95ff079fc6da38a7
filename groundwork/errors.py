"""The project's exception types: bad input, and faults that are not the input's.

Anything raised as :class:`InvalidInput` is a mistake in what the user asked for (an
unknown environment, a malformed override, a partition that misses agents).  The
command line turns it into one line on stderr and exit code 2; everything else is a
bug and keeps its traceback.

A :class:`Fault` is trouble that came from outside the request while the work ran: a
write the file system refused (:class:`WriteFailed`) or an environment that raised or
returned non-finite numbers (:class:`EnvFailed`).  The command line turns it into one
line that says what is still complete and how to go on, and exit code 1.
"""

from __future__ import annotations

import errno
from pathlib import Path


class InvalidInput(ValueError):
    """Bad input from a user: the message names the offending key or value."""


class TrainingDiverged(InvalidInput):
    """A loss became NaN or infinite; the update that produced it was not applied."""


class Fault(Exception):
    """A failure from outside the request (the disk, the user's env); the message says
    what was kept.  ``cause_traceback`` says whether the cause's traceback is worth
    showing (the user's own code raised) or not (the OS said no)."""

    cause_traceback = False


# errno -> what a user reads; the rest use the OS's own words
WRITE_CAUSES = {
    errno.ENOSPC: "no space left on device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EROFS: "read-only file system",
    errno.EIO: "input/output error",
}


class WriteFailed(Fault):
    """The file system refused a write of ``path``; nothing half-written was left there."""

    def __init__(self, path: str | Path, cause: OSError) -> None:
        self.path, self.cause = Path(path), cause
        reason = WRITE_CAUSES.get(cause.errno) or (cause.strerror or type(cause).__name__).lower()
        self.reason = reason
        super().__init__(f"{reason} while writing {self.path}")


class EnvFailed(Fault):
    """The environment raised (``__cause__`` is its error) or returned non-finite numbers."""

    def __init__(self, message: str, *, raised: bool) -> None:
        super().__init__(message)
        self.cause_traceback = raised
