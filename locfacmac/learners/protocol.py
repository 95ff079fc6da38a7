"""What a learner offers the training loop, evaluation and discovery (ARCHITECTURE.md, "Learners")."""

from __future__ import annotations

from typing import Protocol

import torch
from torch import Tensor, nn

from locfacmac.buffer import EpisodeBatch
from locfacmac.learners.inputs import InputSpec
from locfacmac.networks import AgentNet


class Learner(Protocol):
    """A learner holds its networks and optimisers; it gets batches and returns metrics.

    It never holds the runner, the logger or the environment.  Acting is the argmax of
    ``policy``'s outputs (Q-values or actor logits), with epsilon-greedy exploration
    around it (``locfacmac.acting``).
    """

    policy: AgentNet  # the per-agent net that acts
    inputs: InputSpec  # what policy reads at each step
    member: Tensor  # [N, K]: member[i, k] = 1 when agent i is in block k

    def update(self, batch: EpisodeBatch, generator: torch.Generator) -> dict[str, float]:
        """One gradient step on ``batch``; the losses and values to log."""
        ...

    def modules(self) -> dict[str, nn.Module]:
        """Every network by name, target copies included (checkpoints save them all)."""
        ...

    def optimisers(self) -> dict[str, torch.optim.Optimizer]:
        """Every optimiser by name."""
        ...
