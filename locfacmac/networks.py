"""Per-agent networks evaluated for all agents in one call (paper Section V-B).

No parameter sharing is the paper's setting, so every agent (or block) owns its
weights; they are stored stacked along a group axis and applied with one einsum
instead of a Python loop over agents.  ``groups=1`` shares one set of weights.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn


class GroupedLinear(nn.Module):
    """``G`` independent linear layers applied at once: ``[..., G, in] -> [..., G, out]``.

    With ``groups=1`` the single layer is broadcast over whatever group axis the input has.
    Each group is initialised like ``nn.Linear`` (uniform in +-1/sqrt(in)).
    """

    def __init__(self, groups: int, in_features: int, out_features: int) -> None:
        super().__init__()
        bound = 1 / math.sqrt(in_features)
        self.weight = nn.Parameter(torch.empty(groups, in_features, out_features).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(groups, out_features).uniform_(-bound, bound))

    def forward(self, x: Tensor) -> Tensor:
        return torch.einsum("...gi,gio->...go", x, self.weight) + self.bias


class GroupedGRUCell(nn.Module):
    """A GRU cell per group (the gate equations of ``torch.nn.GRUCell``): ``[..., G, *]``."""

    def __init__(self, groups: int, in_features: int, hidden: int) -> None:
        super().__init__()
        self.hidden = hidden
        self.input_map = GroupedLinear(groups, in_features, 3 * hidden)
        self.hidden_map = GroupedLinear(groups, hidden, 3 * hidden)

    def forward(self, x: Tensor, h: Tensor) -> Tensor:
        gi = self.input_map(x)
        gh = self.hidden_map(h)
        i_r, i_z, i_n = gi.chunk(3, -1)
        h_r, h_z, h_n = gh.chunk(3, -1)
        reset = torch.sigmoid(i_r + h_r)
        update = torch.sigmoid(i_z + h_z)
        candidate = torch.tanh(i_n + reset * h_n)
        return (1 - update) * candidate + update * h


class RecurrentAgents(nn.Module):
    """Linear -> ReLU -> GRU(hidden) -> Linear for every agent: the actor of the paper,
    and the per-agent Q-network of the value learner.

    Input per agent: own observation, own last action (one-hot) and, optionally, a
    one-hot agent id; output ``[..., N, n_actions]`` (logits or Q-values).
    """

    def __init__(self, n_agents: int, input_dim: int, n_actions: int, hidden: int = 64,
                 share: bool = False) -> None:  # fmt: skip
        super().__init__()
        groups = 1 if share else n_agents
        self.n_agents, self.hidden = n_agents, hidden
        self.encode = GroupedLinear(groups, input_dim, hidden)
        self.cell = GroupedGRUCell(groups, hidden, hidden)
        self.head = GroupedLinear(groups, hidden, n_actions)

    def initial_state(self, batch: int) -> Tensor:
        return torch.zeros(batch, self.n_agents, self.hidden, device=self.head.weight.device)  # [B, N, H]

    def forward(self, inputs: Tensor, h: Tensor) -> tuple[Tensor, Tensor]:
        """One time step: ``inputs [B, N, input_dim]``, ``h [B, N, H]`` -> ``(out [B, N, A], h')``."""
        h = self.cell(torch.relu(self.encode(inputs)), h)
        return self.head(h), h


class AgentCritics(nn.Module):
    """Q_i(o_i, a_i) for every agent: three linear layers of width ``hidden`` (paper Section V-B).

    ``actions`` may be one-hot or a (straight-through) relaxed sample, so gradients reach
    the actors; output ``[..., N]``.
    """

    def __init__(self, n_agents: int, obs_dim: int, n_actions: int, hidden: int = 64,
                 share: bool = False) -> None:  # fmt: skip
        super().__init__()
        groups = 1 if share else n_agents
        self.layers = nn.ModuleList(
            [
                GroupedLinear(groups, obs_dim + n_actions, hidden),
                GroupedLinear(groups, hidden, hidden),
                GroupedLinear(groups, hidden, 1),
            ]
        )

    def forward(self, obs: Tensor, actions: Tensor) -> Tensor:
        x = torch.cat([obs, actions], -1)
        x = torch.relu(self.layers[0](x))
        x = torch.relu(self.layers[1](x))
        return self.layers[2](x).squeeze(-1)
