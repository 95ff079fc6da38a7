"""Where a run's metrics go besides ``metrics.csv`` (which is always written and is the
record): TensorBoard events, and Weights & Biases where ``logger=wandb``.

``logger`` is ``tensorboard`` (the default: events under ``tensorboard/`` when
tensorboard is installed, and the run's settings with its final test return as hparams),
``wandb`` (TensorBoard as well, and a W&B run in ``wandb/``, offline unless ``WANDB_MODE``
says otherwise, so it needs no network) or ``none``.

A resumed run writes its TensorBoard events afresh from the rows ``metrics.csv`` kept.
TensorBoard's own purge-by-step relies on the order of event files, which is their
creation time in whole seconds, so a run restarted within a second of being killed could
keep the killed run's later events.  W&B resumes the same run id and is sent the rows from
the checkpoint on.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path
from typing import Any

from groundwork.errors import InvalidInput
from groundwork.files import refused_writes

LOGGERS = ("tensorboard", "wandb", "none")


class RunLogs:
    """The optional sinks of one run; ``row`` sends a metrics row, ``close`` ends them.

    A write these sinks' files cannot take (TensorBoard's writer raises it at the next
    call after its thread met it) is :class:`WriteFailed` naming the sink's folder."""

    def __init__(self, out: Path, logger: str, settings: dict[str, Any], kept: list[dict[str, Any]]) -> None:
        self.out, self.settings = out, settings
        self.board = self.wandb = None
        with refused_writes(out / "tensorboard"):
            self.board = tensorboard_writer(out) if logger != "none" else None
            for row in kept:
                self._board_row(numbers_of(row), row["t_env"])
        with refused_writes(out / "wandb"):
            self.wandb = wandb_run(out, settings, resumed=bool(kept)) if logger == "wandb" else None

    def _board_row(self, numbers: dict[str, float], step: int) -> None:
        if self.board is not None:
            for key, value in numbers.items():
                self.board.add_scalar(key, value, step)

    def row(self, row: dict[str, Any]) -> None:
        numbers = numbers_of(row)
        with refused_writes(self.out / "tensorboard"):
            self._board_row(numbers, row["t_env"])
        if self.wandb is not None:
            with refused_writes(self.out / "wandb"):
                self.wandb.log(numbers, step=int(row["t_env"]))

    def flush(self) -> None:
        if self.board is not None:  # a crashed run's events then show it up to its checkpoint
            with refused_writes(self.out / "tensorboard"):
                self.board.flush()

    def finished(self, final: dict[str, Any]) -> None:
        """The run's settings beside its final test return, for TensorBoard's hparams tab."""
        if self.board is not None and final:
            hparams = {k: v for k, v in self.settings.items() if isinstance(v, (int, float, str, bool))}
            with refused_writes(self.out / "tensorboard"):
                self.board.add_hparams(hparams, {f"final/{k}": v for k, v in final.items()}, run_name=".")
        if self.wandb is not None:
            self.wandb.summary.update(final)

    def close(self) -> None:
        board, self.board = self.board, None
        if board is not None:
            with refused_writes(self.out / "tensorboard"):
                board.close()
        run, self.wandb = self.wandb, None
        if run is not None:
            with refused_writes(self.out / "wandb"):
                run.finish()


def numbers_of(row: dict[str, Any]) -> dict[str, float]:
    return {k: v for k, v in row.items() if k != "t_env" and isinstance(v, (int, float))}


def tensorboard_writer(out: Path) -> Any:
    """A fresh SummaryWriter in ``out/tensorboard``, or None without tensorboard."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    shutil.rmtree(out / "tensorboard", ignore_errors=True)
    return SummaryWriter(str(out / "tensorboard"))


def wandb_run(out: Path, settings: dict[str, Any], *, resumed: bool) -> Any:
    wandb = import_wandb()
    run_id = hashlib.sha1(str(out.resolve()).encode()).hexdigest()[:12]  # one run per folder
    return wandb.init(
        project=os.environ.get("WANDB_PROJECT", "locfacmac"),
        name=out.name,
        id=run_id,
        dir=str(out),
        config=settings,
        mode=os.environ.get("WANDB_MODE", "offline"),
        resume="allow" if resumed else None,
        reinit="finish_previous",
    )


def check_logger(value: Any) -> None:
    """A known logger whose package is there: checked before a run writes anything."""
    if value not in LOGGERS:
        raise InvalidInput(f"train: logger must be one of {', '.join(LOGGERS)}, got {value!r}")
    if value == "wandb":
        import_wandb()


def import_wandb() -> Any:
    try:
        import wandb
    except ImportError:
        raise InvalidInput("logger=wandb needs Weights & Biases: pip install wandb") from None
    return wandb
