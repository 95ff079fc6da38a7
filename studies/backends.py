"""Where cells run: ``local`` (a process pool on this machine) or ``ray`` (one Ray task per cell).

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
import multiprocessing
import os
import secrets
import tempfile
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from groundwork.errors import InvalidInput
from groundwork.files import write_text
from studies.cell_run import RESULT, pack_dir, run_cell, unpack_dir
from studies.cells import Cell

BACKENDS = ("local", "ray")
TOKEN = ".study_token"
POLL_S = 2.0


def default_workers() -> int:
    return max(os.cpu_count() or 1, 1)


def cell_args(study_dir: Path, cell: Cell, episodes: int, eval_seed: int) -> tuple:
    return str(study_dir / cell.path), cell.config.to_dict(), episodes, eval_seed


def exit_with_parent() -> None:
    """Pool initializer: end this worker when the study process is gone.  A study killed
    on its own (``kill PID``, the OOM killer) would otherwise leave its workers training,
    and a re-run would then write the same cells from two processes."""
    parent = multiprocessing.parent_process()
    if parent is not None:
        threading.Thread(target=lambda: (parent.join(), os._exit(1)), daemon=True).start()


def run_local(
    study_dir: Path,
    cells: Sequence[Cell],
    *,
    episodes: int,
    eval_seed: int,
    workers: int,
    on_tick: Any = None,
    work: Callable[..., dict[str, Any]] = run_cell,
) -> Iterator[tuple[Cell, dict[str, Any]]]:
    """Cells in a pool of ``workers`` fresh (spawned) processes.

    A worker that dies outright (killed for memory, a segfault) breaks the whole pool:
    the cells that had started are recorded as failed (a re-run resumes them from their
    checkpoints) and the ones that had not are run in a new pool."""
    # spawn, not fork: the parent has already used torch's thread pools (discovery), and a
    # forked child can deadlock in them
    context = multiprocessing.get_context("spawn")
    queue, breaks = list(cells), {c.path: 0 for c in cells}
    while queue:
        with ProcessPoolExecutor(
            max_workers=workers, mp_context=context, initializer=exit_with_parent
        ) as pool:
            pending = {pool.submit(work, *cell_args(study_dir, c, episodes, eval_seed)): c for c in queue}
            queue = []
            try:
                while pending:
                    done, _ = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
                    for future in done:
                        cell = pending.pop(future)
                        try:
                            yield cell, future.result()
                        except BrokenProcessPool:
                            breaks[cell.path] += 1
                            if (study_dir / cell.path / "metrics.csv").exists() or breaks[cell.path] > 2:
                                yield (
                                    cell,
                                    record_failure(
                                        study_dir / cell.path,
                                        "the worker process died "
                                        "(killed for memory, or a crash outside Python)",
                                    ),
                                )
                            else:
                                queue.append(cell)
                    if on_tick is not None:
                        on_tick()
            except BaseException:
                for future in pending:
                    future.cancel()
                raise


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
