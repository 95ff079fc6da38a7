"""Matplotlib plumbing shared by the environments' ``render_frame`` and the GIF writer."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from groundwork.files import atomic_path

# Colours for groups, blocks and agents; tab10 without its grey.
PALETTE = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
    "#8c564b", "#e377c2", "#bcbd22", "#17becf",
)  # fmt: skip


def new_figure(width: float, height: float, dpi: int = 80) -> Figure:
    """A figure on its own Agg canvas: no pyplot, so no global state and no display."""
    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: Path, svg: bool = False) -> list[Path]:
    """Write ``fig`` atomically as ``path`` (its suffix names the format), and beside it as SVG."""
    paths = [path] + ([path.with_suffix(".svg")] if svg else [])
    for p in paths:
        with atomic_path(p) as tmp:
            # tight: a legend beside the axes keeps long names whole
            fig.savefig(tmp, format=p.suffix.lstrip("."), dpi=100, bbox_inches="tight")
    return paths


def figure_to_array(fig: Figure) -> np.ndarray:
    """Draw ``fig`` and return its pixels ``[H, W, 3]`` (uint8)."""
    canvas = fig.canvas
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def colour(index: int) -> str:
    return PALETTE[index % len(PALETTE)]


def write_gif(frames: Sequence[np.ndarray], path: str | Path, fps: float = 8.0) -> Path:
    """Write RGB frames as a looping GIF, atomically."""
    from PIL import Image

    if not frames:
        raise ValueError("write_gif needs at least one frame")
    images = [Image.fromarray(frame) for frame in frames]
    with atomic_path(path) as tmp:
        images[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=int(1000 / fps),
            loop=0,
        )
    return Path(path)
