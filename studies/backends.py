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

import contextlib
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

from groundwork import jsonfile, stopping
from groundwork.errors import InvalidInput
from groundwork.files import write_text
from studies.cell_run import RESULT, pack_dir, read_result, run_cell, unpack_dir
from studies.cells import Cell

BACKENDS = ("local", "ray")
# a Ray cell that a stop reached: it has a checkpoint and no result, and a re-run resumes it
STOPPED_RESULT = {"status": "stopped", "error": "stopped by a signal at a checkpoint; a re-run resumes it"}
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
                    result = record_failure(study_dir / cell.path, worker_end(proc.returncode))
                yield cell, result
            if on_tick is not None and (ended or time.monotonic() - ticked >= POLL_S):
                on_tick()
                ticked = time.monotonic()
            if not ended:
                time.sleep(WORKER_POLL_S)
            stopping.stop_if_requested()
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


def worker_end(code: int) -> str:
    """Why a worker that left no result ended, from its exit code."""
    if code in (130, 143):
        return f"its worker was stopped by {'SIGINT' if code == 130 else 'SIGTERM'}; a re-run resumes it"
    return f"the worker process died (exit code {code}: killed for memory, or a crash outside Python)"


STOP_GRACE_S = 20.0  # a stopped cell's time to finish its iteration and write its checkpoint


def stop_workers(procs: Sequence[subprocess.Popen], grace_s: float = STOP_GRACE_S) -> None:
    """Stop the workers still running (the study was interrupted or sent SIGTERM) and reap
    them.  Each gets SIGTERM and checkpoints its cell at its next safe point (killed only
    past ``grace_s``); a re-run resumes it.  Signals that come meanwhile wait, so a second
    SIGTERM cannot orphan a worker mid-checkpoint (a worker ends with its study)."""
    with stopping.safe_points():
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
    write_text(cell_dir / RESULT, jsonfile.dumps(result))
    return result


def ray_cell(
    token: str,
    study_dir: str,
    cell_path: str,
    config: dict[str, Any],
    episodes: int,
    eval_seed: int,
    before: bytes,
) -> tuple[dict[str, Any], bytes | None, str]:
    """A Ray task: run the cell where the study directory is, or in a temporary copy.
    Returns the result, the cell's files when they were made in a copy, and the node."""
    ray = require_ray()
    node = ray.get_runtime_context().get_node_id() if ray.is_initialized() else "local"
    marker = Path(study_dir) / TOKEN
    if marker.is_file() and marker.read_text() == token:
        return stoppable_cell(str(Path(study_dir) / cell_path), config, episodes, eval_seed), None, node
    with tempfile.TemporaryDirectory() as scratch:
        unpack_dir(before, scratch)
        return stoppable_cell(scratch, config, episodes, eval_seed), pack_dir(scratch), node


def stoppable_cell(cell_dir: str, config: dict[str, Any], episodes: int, eval_seed: int) -> dict[str, Any]:
    """``run_cell`` in a Ray task.  ray.cancel raises KeyboardInterrupt through the SIGINT
    handler: with ours (for the task only), a cancelled cell checkpoints at its next safe
    point and ends with :data:`STOPPED_RESULT`."""
    with stopping.installed():
        try:
            return run_cell(cell_dir, config, episodes, eval_seed)
        except stopping.Stopped:
            return dict(STOPPED_RESULT)


def require_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise InvalidInput("--backend ray needs Ray: pip install 'locfacmac[distributed]'") from None
    return ray


@contextlib.contextmanager
def worker_niceness_zero() -> Iterator[None]:
    """Ray starts its workers at nice 15 unless told otherwise; beside two busy processes
    a cell then got about 4% of a core and the local Ray study crawled (BENCHMARKS.md,
    "The suite under load").  A local runtime's workers run at the study's own priority,
    as the local backend's children do."""
    before = os.environ.get(NICENESS)
    os.environ[NICENESS] = "0"
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(NICENESS, None)
        else:
            os.environ[NICENESS] = before


NICENESS = "RAY_worker_niceness"  # read by the raylet when ray.init starts one
RAY_ATTEMPTS = 3  # a cell whose worker or node dies is run again, up to this many runs in all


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
    """Cells as Ray tasks on a local Ray runtime of ``workers`` CPUs, or on the cluster at
    ``address``.

    A cell whose worker or node dies is run again by the study itself (not by Ray's silent
    task retries), from the files the driver holds for it, up to :data:`RAY_ATTEMPTS` runs;
    each time a line says so.  Its ``result.json`` records the node that finished it and
    the number of runs it took."""
    ray = require_ray()
    token = secrets.token_hex(16)
    marker = study_dir / TOKEN
    marker.write_text(token)
    started_here = not ray.is_initialized()
    if started_here:
        options: dict[str, Any] = {"log_to_driver": False, "configure_logging": False}
        if address:
            ray.init(address=address, **options)
        else:
            with worker_niceness_zero():
                ray.init(num_cpus=workers, include_dashboard=False, **options)
        # ray.init puts a SIGTERM handler of its own in the driver that aborts the
        # process (exit -6) with the cells unsaved; ours stops them first
        stopping.install()
    try:
        task = ray.remote(max_retries=0)(ray_cell)
        refs: dict[Any, Cell] = {}
        attempts: dict[str, int] = {}

        def submit(cell: Cell) -> None:
            path, config, eps, seed = cell_args(study_dir, cell, episodes, eval_seed)
            threads = int(config.get("threads", 1))
            attempts[cell.path] = attempts.get(cell.path, 0) + 1
            ref = task.options(num_cpus=threads).remote(
                token, str(study_dir), cell.path, config, eps, seed, pack_dir(path)
            )
            refs[ref] = cell

        for cell in cells:
            submit(cell)
        try:
            yield from ray_results(ray, study_dir, refs, attempts, submit, on_tick)
        except BaseException:
            stop_ray_cells(ray, study_dir, refs)
            raise
    finally:
        marker.unlink(missing_ok=True)
        if started_here:
            ray.shutdown()


def ray_results(
    ray: Any,
    study_dir: Path,
    refs: dict[Any, Cell],
    attempts: dict[str, int],
    submit: Callable[[Cell], None],
    on_tick: Any,
) -> Iterator[tuple[Cell, dict[str, Any]]]:
    """``(cell, result)`` as the Ray tasks in ``refs`` finish, running lost ones again."""
    while refs:
        done, _ = ray.wait(list(refs), num_returns=1, timeout=POLL_S)
        stopping.stop_if_requested()
        for ref in done:
            cell = refs.pop(ref)
            try:
                result, files, node = ray.get(ref)
            except ray.exceptions.RayError as error:
                if isinstance(error, ray.exceptions.RayTaskError):
                    raise  # a bug in the cell code itself: run_cell records everything else
                lost = f"its worker or node died ({type(error).__name__})"
                if attempts[cell.path] < RAY_ATTEMPTS:
                    print(
                        f"cell {cell.path}: {lost}; running it again (run {attempts[cell.path] + 1})",
                        flush=True,
                    )
                    submit(cell)
                    continue
                result, files, node = record_failure(study_dir / cell.path, lost), None, "?"
            if files is not None:
                unpack_dir(files, study_dir / cell.path)
            result = {**result, "node": node, "attempts": attempts[cell.path]}
            write_text(study_dir / cell.path / RESULT, jsonfile.dumps(result))
            yield cell, result
        if on_tick is not None:
            on_tick()


def stop_ray_cells(ray: Any, study_dir: Path, refs: dict[Any, Cell], grace_s: float = STOP_GRACE_S) -> None:
    """Cancel the running cells, which then checkpoint (see ``ray_cell``), and bring back
    the files of those that trained in a copy; no result is recorded, so a re-run resumes
    them."""
    with stopping.safe_points():
        for ref in refs:
            ray.cancel(ref)
        done, _ = ray.wait(list(refs), num_returns=len(refs), timeout=grace_s)
        for ref in done:
            try:
                _, files, _ = ray.get(ref)
            except ray.exceptions.RayError:
                continue  # cancelled before it started, or lost: nothing to bring back
            if files is not None:
                unpack_dir(files, study_dir / refs[ref].path)
