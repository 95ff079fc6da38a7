"""Where cells run: ``local`` (a child process per cell on this machine) or ``ray`` (one Ray task per cell).

A backend takes the pending cells and yields ``(cell, result)`` as each finishes; the
caller watches progress through the cells' own ``metrics.csv`` files.  Both run the
same ``run_cell`` on the same config, so a cell's metrics do not depend on the backend.

Ray tasks find the study directory through a token file: on a node that sees the same
directory (this machine, or a shared filesystem) the task writes there directly;
elsewhere it trains in a temporary directory, starting from a copy of whatever the cell
had (a partial checkpoint), and sends the files back for the driver to write.
"""

from __future__ import annotations

import json
import os
import secrets
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from groundwork.errors import InvalidInput
from groundwork.files import write_text
from studies.cell_run import RESULT, pack_dir, read_result, run_cell, unpack_dir
from studies.cells import Cell

BACKENDS = ("local", "ray")
TOKEN = ".study_token"
POLL_S = 2.0  # how often the progress callback runs
WORKER_POLL_S = 0.2  # how often finished local workers are looked for


def default_workers() -> int:
    return max(os.cpu_count() or 1, 1)


def cell_args(study_dir: Path, cell: Cell, episodes: int, eval_seed: int) -> tuple:
    return str(study_dir / cell.path), cell.config.to_dict(), episodes, eval_seed


def run_local(
    study_dir: Path,
    cells: Sequence[Cell],
    *,
    episodes: int,
    eval_seed: int,
    workers: int,
    on_tick: Callable[[], None] | None = None,
    work: str = "studies.cell_run:run_cell",
) -> Iterator[tuple[Cell, dict[str, Any]]]:
    """Each cell in a fresh Python process of its own (``studies.cell_worker``), at most
    ``workers`` at once, in the order given.

    ``work`` names the function a worker calls with ``(cell_dir, config, episodes,
    eval_seed)``.  A worker that dies without writing its ``result.json`` (killed for
    memory, a crash outside Python) fails its cell and the others go on; a re-run
    resumes it from its checkpoint."""
    queue = list(cells)
    running: dict[subprocess.Popen, Cell] = {}
    ticked = time.monotonic()
    try:
        while queue or running:
            while queue and len(running) < workers:
                cell = queue.pop(0)
                running[start_worker(work, cell_args(study_dir, cell, episodes, eval_seed))] = cell
            ended = [proc for proc in running if proc.poll() is not None]
            for proc in ended:
                cell = running.pop(proc)
                result = read_result(study_dir / cell.path)
                if result is None or proc.returncode != 0:
                    result = record_failure(
                        study_dir / cell.path,
                        f"the worker process died (exit code {proc.returncode}: killed for memory, or a "
                        "crash outside Python)",
                    )
                yield cell, result
            if on_tick is not None and (ended or time.monotonic() - ticked >= POLL_S):
                on_tick()
                ticked = time.monotonic()
            if not ended:
                time.sleep(WORKER_POLL_S)
    finally:
        stop_workers(list(running))


def start_worker(work: str, args: tuple) -> subprocess.Popen:
    job = json.dumps({"work": work, "args": list(args), "parent": os.getpid()})
    proc = subprocess.Popen(
        [sys.executable, "-m", "studies.cell_worker"],
        stdin=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    proc.stdin.write(job)
    proc.stdin.close()
    return proc


def stop_workers(procs: Sequence[subprocess.Popen], grace_s: float = 5.0) -> None:
    """End the workers still running (the study was interrupted) and reap them; each one's
    cell resumes from its last checkpoint on a re-run."""
    for proc in procs:
        if proc.poll() is None:
            proc.terminate()
    deadline = time.monotonic() + grace_s
    for proc in procs:
        try:
            proc.wait(timeout=max(deadline - time.monotonic(), 0.01))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def record_failure(cell_dir: Path, error: str) -> dict[str, Any]:
    result = {"status": "failed", "error": error}
    write_text(cell_dir / RESULT, json.dumps(result, indent=1))
    return result


def ray_cell(
    token: str,
    study_dir: str,
    cell_path: str,
    config: dict[str, Any],
    episodes: int,
    eval_seed: int,
    before: bytes,
) -> tuple[dict[str, Any], bytes | None]:
    """A Ray task: run the cell where the study directory is, or in a temporary copy."""
    marker = Path(study_dir) / TOKEN
    if marker.is_file() and marker.read_text() == token:
        return run_cell(str(Path(study_dir) / cell_path), config, episodes, eval_seed), None
    with tempfile.TemporaryDirectory() as scratch:
        unpack_dir(before, scratch)
        result = run_cell(scratch, config, episodes, eval_seed)
        return result, pack_dir(scratch)


def require_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise InvalidInput("--backend ray needs Ray: pip install 'locfacmac[distributed]'") from None
    return ray


def run_ray(
    study_dir: Path,
    cells: Sequence[Cell],
    *,
    episodes: int,
    eval_seed: int,
    workers: int,
    address: str | None = None,
    on_tick: Any = None,
) -> Iterator[tuple[Cell, dict[str, Any]]]:
    """Cells as Ray tasks (retried up to twice if a worker or node dies) on a local Ray
    runtime of ``workers`` CPUs, or on the cluster at ``address``."""
    ray = require_ray()
    token = secrets.token_hex(16)
    marker = study_dir / TOKEN
    marker.write_text(token)
    started_here = not ray.is_initialized()
    if started_here:
        options: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,
            "configure_logging": False,
        }
        if address:
            ray.init(address=address, **options)
        else:
            ray.init(num_cpus=workers, **options)
    try:
        task = ray.remote(max_retries=2)(ray_cell)
        refs = {}
        for cell in cells:
            path, config, eps, seed = cell_args(study_dir, cell, episodes, eval_seed)
            threads = int(config.get("threads", 1))
            refs[
                task.options(num_cpus=threads).remote(
                    token, str(study_dir), cell.path, config, eps, seed, pack_dir(path)
                )
            ] = cell
        while refs:
            done, _ = ray.wait(list(refs), num_returns=1, timeout=POLL_S)
            for ref in done:
                cell = refs.pop(ref)
                result, files = ray.get(ref)
                if files is not None:
                    unpack_dir(files, study_dir / cell.path)
                yield cell, result
            if on_tick is not None:
                on_tick()
    finally:
        marker.unlink(missing_ok=True)
        if started_here:
            ray.shutdown()
