"""Running one cell, in whatever process or node a backend gives it.

``run_cell`` trains (resuming from the cell's checkpoint when one is there), evaluates
``final.pt`` greedily on the study's evaluation episodes and ``best.pt`` (the best greedy
test's weights) on :data:`ABSOLUTE_FACTOR` times as many (marl-eval's absolute metric,
the study's headline), and writes ``result.json`` last, so a cell with a ``result.json``
whose status is ``done`` is finished and anything else is partial.  Errors (a diverged
run, bad input, a crash in the learner) are caught and recorded in ``result.json`` as
``failed`` with the error line, so one failing cell never stops the others.
"""

from __future__ import annotations

import io
import json
import tarfile
import time
import traceback
from pathlib import Path
from typing import Any

from groundwork import jsonfile
from groundwork.files import atomic_path, write_text

RESULT = "result.json"
# marl-eval's absolute metric: the run's best policy re-evaluated at the end on ten times
# the episodes of the final evaluation, so the headline does not hang on the last update
# (a hallway run's final weights fell back on 3 of 5 seeds while best.pt held the maximum)
ABSOLUTE_FACTOR = 10


def read_result(cell_dir: str | Path) -> dict[str, Any] | None:
    path = Path(cell_dir) / RESULT
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError:
        return None


def is_done(cell_dir: str | Path) -> bool:
    result = read_result(cell_dir)
    return result is not None and result.get("status") == "done"


def run_cell(cell_dir: str, config: dict[str, Any], episodes: int, eval_seed: int) -> dict[str, Any]:
    """Train the cell's config into ``cell_dir``, evaluate it and record the outcome."""
    from locfacmac.evaluation import evaluate
    from locfacmac.train_config import train_config_from_dict
    from locfacmac.training import train

    started = time.perf_counter()
    out = Path(cell_dir)
    try:
        trained = train(train_config_from_dict(config, cell_dir), out, resume=True, show_progress=False)
        final = evaluate(out / "final.pt", episodes, seed=eval_seed)
        # A run that was never tested (a log interval past its steps) has no best.pt.
        best = out / "best.pt" if (out / "best.pt").is_file() else out / "final.pt"
        absolute = evaluate(best, ABSOLUTE_FACTOR * episodes, seed=eval_seed)
        result = {
            "status": "done",
            "t_env": trained.t_env,
            "updates": trained.updates,
            "train_wall_s": trained.wall_s,
            "final_return": final.mean,
            "final_return_low": final.low,
            "final_return_high": final.high,
            "final_returns": list(final.returns),
            "reference": final.reference,
            "final_fraction_of_reference": final.fraction_of_reference,
            "absolute_return": absolute.mean,
            "absolute_return_low": absolute.low,
            "absolute_return_high": absolute.high,
            "absolute_returns": list(absolute.returns),
            "absolute_of": best.name,
        }
    except Exception as error:  # noqa: BLE001 - every failure is recorded, the study goes on
        line = str(error).splitlines()[0] if str(error) else type(error).__name__
        result = {
            "status": "failed",
            "error": f"{type(error).__name__}: {line}",
            "traceback": traceback.format_exc(limit=6),
        }
    result["wall_s"] = time.perf_counter() - started
    write_text(out / RESULT, jsonfile.dumps(result))
    return result


def pack_dir(path: str | Path) -> bytes:
    """The files of a cell directory as one tar archive (for a node that cannot see it)."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as tar:
        if Path(path).is_dir():
            for file in sorted(Path(path).iterdir()):
                if file.is_file() and not file.name.startswith("."):
                    tar.add(file, arcname=file.name)
    return buffer.getvalue()


def unpack_dir(data: bytes, path: str | Path) -> None:
    """Write the files of ``pack_dir``'s archive into ``path``, each atomically."""
    if not data:
        return
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        for member in tar.getmembers():
            if member.isfile() and "/" not in member.name and not member.name.startswith("."):
                content = tar.extractfile(member).read()
                with atomic_path(Path(path) / member.name) as tmp:
                    tmp.write_bytes(content)
