"""Commands run a few at a time, one thread each: the next starts as soon as one ends, so
every run shares the machine with the same number of others (their wall times compare)."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Job:
    name: str
    argv: tuple[str, ...]
    folder: Path  # made for the job; its output goes to folder/log


def one_thread() -> dict[str, str]:
    return {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def start(job: Job) -> subprocess.Popen:
    job.folder.mkdir(parents=True, exist_ok=True)
    with open(job.folder / "log", "w") as log:
        return subprocess.Popen(
            job.argv, cwd=job.folder, env=one_thread(), stdout=log, stderr=subprocess.STDOUT,
            start_new_session=True,
        )  # fmt: skip


def stop(proc: subprocess.Popen) -> None:
    """SIGTERM (``locfac`` checkpoints and exits), then SIGKILL after a minute."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def run_queue(jobs: list[Job], parallel: int, seconds: float | None = None) -> None:
    """Every job to its end, or stopped after ``seconds`` of wall time, ``parallel`` at a time."""
    queue, running = list(jobs), {}
    try:
        while queue or running:
            while queue and len(running) < parallel:
                job = queue.pop(0)
                running[job] = (start(job), time.monotonic() + seconds if seconds else float("inf"))
            time.sleep(1.0)
            for job, (proc, deadline) in list(running.items()):
                if proc.poll() is not None or time.monotonic() >= deadline:
                    stop(proc)
                    del running[job]
                    print(f"{job.name}: ended (exit {proc.returncode})", flush=True)
    finally:
        for proc, _ in running.values():
            stop(proc)
