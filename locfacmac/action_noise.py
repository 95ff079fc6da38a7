"""Gaussian noise on continuous actions: exploration while acting, and TD3's target smoothing.

Its own module because both ``locfacmac.acting`` and the deterministic learner draw it, and
the learners package must not import the acting module that imports it.
"""

from __future__ import annotations

import torch
from torch import Tensor


def gaussian_noise(
    shape: torch.Size,
    scale: float,
    clip: float | None,
    generator: torch.Generator | None,
    device: torch.device,
) -> Tensor:
    """Normal noise of standard deviation ``scale``, clipped to +-``clip`` where given."""
    cpu = generator.device if generator is not None else "cpu"
    noise = torch.randn(shape, generator=generator, device=cpu) * scale
    if clip is not None:
        noise = noise.clamp(-clip, clip)
    return noise.to(device)  # drawn on the CPU: one stream, whatever the device
