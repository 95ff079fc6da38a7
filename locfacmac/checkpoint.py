"""Checkpoint files: written atomically, read back with a clear error when unusable."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import torch

from groundwork.errors import InvalidInput, WriteFailed
from groundwork.files import atomic_path

FORMAT = "locfacmac-checkpoint-1"


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> Path:
    """``torch.save`` to a temporary file beside ``path``, then rename: never half-written.

    torch's zip writer turns a refused write into "enforce fail at inline_container.cc
    ... unexpected pos", which names neither the file nor the cause; writing through a
    file object of our own keeps the OS's error, raised as :class:`WriteFailed`."""
    with atomic_path(path) as tmp, open(tmp, "wb") as raw:
        sink = _KeepsWriteError(raw)
        try:
            torch.save({"format": FORMAT, **payload}, sink)
        except RuntimeError:
            if sink.error is None:
                raise
            raise WriteFailed(path, sink.error) from sink.error
    return Path(path)


class _KeepsWriteError(io.RawIOBase):
    """A writable file that remembers the OSError its write raised."""

    def __init__(self, raw: io.BufferedWriter) -> None:
        self.raw, self.error = raw, None

    def writable(self) -> bool:
        return True

    def write(self, data: bytes) -> int:
        try:
            return self.raw.write(data)
        except OSError as error:
            self.error = error
            raise


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if path.is_dir():
        inside = [name for name in ("final.pt", "checkpoint.pt") if (path / name).is_file()]
        hint = f"; give {path / inside[0]}" if inside else "; it holds no final.pt or checkpoint.pt"
        raise InvalidInput(f"{path}: is a folder, not a checkpoint file{hint}")
    if not path.is_file():
        raise InvalidInput(f"{path}: no such checkpoint file")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises several types for a foreign or truncated file
        raise InvalidInput(f"{path}: not a readable checkpoint ({type(error).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise InvalidInput(f"{path}: not a locfacmac checkpoint")
    return payload
