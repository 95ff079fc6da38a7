"""The process a local study runs each cell in: ``python -m studies.cell_worker`` with a JSON
job on stdin, ``{"work": "module:function", "args": [...], "parent": PID}``.

A plain child process rather than a ``multiprocessing`` pool: it shares no semaphores or
queues with the study, so a study killed outright leaves nothing for Python's resource
tracker to warn about, and a user's script needs no ``__main__`` guard.  It ends itself
within a fraction of a second once the study process is gone, so a killed study never
leaves workers writing cells that a re-run would write again.  The outcome is the
``result.json`` the work writes; the exit code only says whether it got that far.
"""

from __future__ import annotations

import importlib
import json
import os
import sys
import threading
import time

from groundwork import stopping

PARENT_POLL_S = 0.2


def exit_with_parent(parent: int) -> None:
    """End this process as soon as ``parent`` is no longer its parent (it died: the
    orphan is re-parented to init or a subreaper)."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def main() -> int:
    job = json.loads(sys.stdin.read())
    exit_with_parent(job["parent"])
    # Ctrl-C reaches the whole process group, and a study that is stopped sends its
    # workers SIGTERM: either way a training cell stops at its next safe point with a
    # checkpoint written, and ends quietly (the study reports the stop once)
    stopping.install()
    module, _, name = job["work"].partition(":")
    try:
        getattr(importlib.import_module(module), name)(*job["args"])
    except stopping.Stopped as stop:
        return stop.exit_code
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
