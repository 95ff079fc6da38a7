"""What the per-agent networks read at each step, built one way for training and for acting.

At step t an agent's recurrent net (actor or Q-network) reads its observation o_t, its
own last action a_{t-1} one-hot (zeros at t = 0), optionally its one-hot id, and
optionally time features of t.  The id is never built as a tensor: the inputs leave it
out and the nets' first layers add agent n's id row (``id_at``,
``GroupedLinear.grouped_ids``), since a one-hot costs N numbers per agent and step; the critics read the same (FACMAC's ``obs_last_action``)
and the block mixers read the global state with the same time features.  Time matters
because every task here is time-limited: without a clock a critic's target is not a
function of its inputs near the end of an episode, and a convention such as "wait, then
arrive on step k" cannot be expressed.

Time encodings (``TrainConfig.time_input``): ``none``; ``fraction``, t / episode_limit;
``onehot``, the one-hot of t over 0..episode_limit; ``fraction_onehot``, both.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor

TIME_INPUTS = ("none", "fraction", "onehot", "fraction_onehot")


@dataclass(frozen=True)
class InputSpec:
    obs_dim: int
    n_agents: int
    n_actions: int
    episode_limit: int
    agent_id: bool = False
    time: str = "none"
    # > 0: actions are ``n_actions`` numbers in [-action_bound, action_bound], read as
    # themselves over the bound; 0: discrete actions, read one-hot
    action_bound: float = 0.0

    @property
    def continuous(self) -> bool:
        return self.action_bound > 0

    def encoded(self, actions: Tensor, dtype: torch.dtype) -> Tensor:
        """Actions as the nets read them: one-hot ``[..., A]``, or over the bound ``[..., D]``."""
        if self.continuous:
            return (actions / self.action_bound).to(dtype)
        return F.one_hot(actions, self.n_actions).to(dtype)

    def __post_init__(self) -> None:
        if self.time not in TIME_INPUTS:
            raise ValueError(f"time input must be one of {', '.join(TIME_INPUTS)}, got {self.time!r}")

    @property
    def time_dim(self) -> int:
        fraction = 1 if self.time in ("fraction", "fraction_onehot") else 0
        onehot = self.episode_limit + 1 if self.time in ("onehot", "fraction_onehot") else 0
        return fraction + onehot

    @property
    def dim(self) -> int:
        """Features per agent and step, the one-hot id's included (what the nets are built for)."""
        return self.width + (self.n_agents if self.agent_id else 0)

    @property
    def width(self) -> int:
        """Numbers per agent and step in the tensors built here (the id left out)."""
        return self.obs_dim + self.n_actions + self.time_dim

    @property
    def id_at(self) -> int | None:
        """Where the one-hot id's rows lie in the nets' first layers (None without ids)."""
        return self.obs_dim + self.n_actions if self.agent_id else None

    def time_features(self, t: Tensor) -> Tensor:
        """``t [...]`` integer steps -> ``[..., time_dim]`` (float32)."""
        parts = []
        if self.time in ("fraction", "fraction_onehot"):
            parts.append((t.float() / max(self.episode_limit, 1))[..., None])
        if self.time in ("onehot", "fraction_onehot"):
            parts.append(F.one_hot(t.clamp(0, self.episode_limit), self.episode_limit + 1).float())
        return torch.cat(parts, -1) if parts else t.new_zeros(*t.shape, 0, dtype=torch.float32)

    def clock(self, T1: int, start: Tensor | None, device: torch.device) -> Tensor:
        """Time features of steps ``start + 0..T1-1``: ``[B, T1, time_dim]``, or ``[1, T1, ...]``
        for whole episodes (``start`` None: every row starts at t = 0)."""
        t = torch.arange(T1, device=device)[None]
        return self.time_features(t if start is None else start[:, None] + t)

    def episodes(
        self, obs: Tensor, actions: Tensor, start: Tensor | None = None, prev: Tensor | None = None
    ) -> Tensor:
        """Runs of steps: ``obs [B, T+1, N, D]``, ``actions [B, T, N]`` -> ``[B, T+1, N, width]``.

        Whole episodes start at t = 0 with no last action; pieces of episodes start at
        ``start [B]`` after ``prev [B, N]`` (-1 where the piece starts its episode; with
        continuous actions ``actions [B, T, N, D]`` and ``prev [B, N, D]``, zeros there)."""
        B, T1, N, _ = obs.shape
        last = obs.new_zeros(B, T1, N, self.n_actions)  # [B, T+1, N, A]
        last[:, 1:] = self.encoded(actions, obs.dtype)
        if prev is not None and self.continuous:  # zeros where the piece starts its episode
            last[:, 0] = self.encoded(prev, obs.dtype)
        elif prev is not None:
            last[:, 0] = F.one_hot(prev.clamp(min=0), self.n_actions).to(obs.dtype) * (prev >= 0)[..., None]
        parts = [obs, last]
        if self.time_dim:
            clock = self.clock(T1, start, obs.device).to(obs.dtype)  # [B|1, T+1, F]
            parts.append(clock[:, :, None].expand(B, T1, N, self.time_dim))
        return torch.cat(parts, -1)

    def step(self, obs: Tensor, last_actions: Tensor | None, t: Tensor) -> Tensor:
        """One step while acting: ``obs [B, N, D]``, ``t [B]`` each copy's step -> ``[B, N, width]``."""
        B, N, _ = obs.shape
        last = (
            obs.new_zeros(B, N, self.n_actions)
            if last_actions is None
            else self.encoded(last_actions, obs.dtype)
        )
        parts = [obs, last]
        if self.time_dim:
            parts.append(self.time_features(t).to(obs.dtype)[:, None].expand(B, N, self.time_dim))
        return torch.cat(parts, -1)

    def observations(self, obs: Tensor, start: Tensor | None = None) -> Tensor:
        """Bare observations with the time features: ``[B, T+1, N, D]`` -> ``[B, T+1, N, D + time_dim]``."""
        if not self.time_dim:
            return obs
        B, T1, N, _ = obs.shape
        clock = self.clock(T1, start, obs.device).to(obs.dtype)
        return torch.cat([obs, clock[:, :, None].expand(B, T1, N, self.time_dim)], -1)

    def episode_states(self, state: Tensor, start: Tensor | None = None) -> Tensor:
        """The mixers' input over runs of steps: ``state [B, T+1, S]`` -> ``[B, T+1, S + time_dim]``."""
        if not self.time_dim:
            return state
        B, T1, _ = state.shape
        clock = self.clock(T1, start, state.device).to(state.dtype)
        return torch.cat([state, clock.expand(B, T1, self.time_dim)], -1)
