"""The vectorised multi-agent environment contract every environment implements.

An environment holds ``B`` independent copies of one task as torch tensors and steps
all of them in one call.  Subclasses write the dynamics for the whole batch
(:meth:`VecEnv._advance`), how to draw fresh episodes for some copies
(:meth:`VecEnv._reset_copies`) and what agents see; this class owns episode clocks,
truncation at ``episode_limit``, the autoreset modes and the random generator.

Autoreset modes, named as in Gymnasium's vector API (``gymnasium.vector.AutoresetMode``):

``next_step`` (default)
    The step that ends a copy's episode returns its last observation with
    ``terminated`` or ``truncated`` set.  The *next* call to :meth:`step` ignores that
    copy's actions, starts a new episode and returns its first observation with reward
    0 and both flags False.
``same_step``
    The step that ends a copy's episode already returns the first observation of the
    next episode; the last observation and state of the ended episode are in
    ``info["final_obs"]`` and ``info["final_state"]`` (rows of copies that did not end
    are the current observation), ``info["final_mask"]`` tells which copies ended.
``disabled``
    Ended copies stay ended until :meth:`reset`: they do not move, earn reward 0 and
    repeat their final ``terminated``/``truncated`` flags.  This is what episode
    collectors use to run ``B`` whole episodes side by side.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import networkx as nx
import numpy as np
import torch
from torch import Tensor

from groundwork.errors import InvalidInput

AUTORESET_MODES = ("next_step", "same_step", "disabled")
CLOCKS = ("t", "_ended", "_last_terminated", "_last_truncated")  # per-copy episode bookkeeping
ACTION_KINDS = ("discrete", "continuous")  # the ``actions`` setting of the envs that offer both


def action_kind(owner: str, value: Any) -> str:
    """``value`` checked as an ``actions`` setting."""
    if value not in ACTION_KINDS:
        raise InvalidInput(f"{owner}: actions must be one of {', '.join(ACTION_KINDS)}, got {value!r}")
    return value


class VecEnv(ABC):
    """``B`` copies of an ``n_agents`` task, stepped together (see the module docstring)."""

    name: ClassVar[str]
    # The tensors that hold the copies' state (attribute -> the axis that indexes copies),
    # besides the episode clocks this class keeps; snapshot() and restore() move them.
    # None: the env cannot be saved and restored.
    copy_state: ClassVar[dict[str, int] | None] = None
    # Agents that share a reward (the Hallway's groups), or None where every agent has its
    # own: the ``groups`` partition and the ``auto`` default read it.
    reward_groups: tuple[tuple[int, ...], ...] | None = None
    n_agents: int
    n_actions: int  # discrete actions 0..n_actions-1 (0 where actions are continuous)
    # Continuous actions: ``action_dim`` > 0 numbers per agent, each in
    # [-action_bound, action_bound]; step() clips what lies outside.  0: discrete.
    action_dim: int = 0
    action_bound: float = 1.0
    obs_dim: int
    state_dim: int
    episode_limit: int

    def __init__(
        self,
        num_envs: int,
        seed: int,
        device: str | torch.device = "cpu",
        autoreset_mode: str = "next_step",
    ) -> None:
        if autoreset_mode not in AUTORESET_MODES:
            raise InvalidInput(
                f"autoreset_mode must be one of {', '.join(AUTORESET_MODES)}, got {autoreset_mode!r}"
            )
        self.num_envs = num_envs
        self.device = torch.device(device)
        self.autoreset_mode = autoreset_mode
        self.generator = torch.Generator(self.device)
        self.generator.manual_seed(seed)
        B = num_envs
        self.t = torch.zeros(B, dtype=torch.long, device=self.device)  # [B] steps taken
        self._ended = torch.zeros(B, dtype=torch.bool, device=self.device)  # [B]
        self._last_terminated = torch.zeros(B, dtype=torch.bool, device=self.device)
        self._last_truncated = torch.zeros(B, dtype=torch.bool, device=self.device)
        self._all = torch.ones(B, dtype=torch.bool, device=self.device)

    # ----------------------------------------------------------------- subclass API
    @abstractmethod
    def _reset_copies(self, mask: Tensor) -> None:
        """Draw a fresh episode for the copies where ``mask`` ([B] bool) is True."""

    @abstractmethod
    def _advance(self, actions: Tensor, live: Tensor) -> tuple[Tensor, Tensor]:
        """Move the copies where ``live`` ([B] bool) is True one step under ``actions``.

        Copies that are not live must not change.  Returns the local rewards
        ``[B, N]`` (zero for copies that are not live) and ``terminated`` ``[B]``.
        """

    @abstractmethod
    def observe(self) -> Tensor:
        """Per-agent observations ``[B, N, obs_dim]`` (float32)."""

    @abstractmethod
    def _state_from(self, obs: Tensor) -> Tensor:
        """The global state ``[B, state_dim]`` given ``obs`` just computed by :meth:`observe`.

        Environments whose state is the observations side by side reuse ``obs``.
        """

    def true_graph(self) -> nx.Graph | None:
        """The dependency graph the task is built on (nodes are agent indices), or None
        where nobody knows it: discovery is there to find it."""
        return None

    def render_frame(self, index: int = 0) -> np.ndarray:
        """An RGB picture ``[H, W, 3]`` (uint8) of copy ``index``."""
        raise InvalidInput(f"{self.name}: this environment does not draw itself, so it cannot be rendered")

    @property
    def physics_state(self) -> Tensor:
        """The physical state, settable, so dynamics can be checked by hand."""
        raise InvalidInput(f"{self.name}: this environment does not expose its physical state")

    # ----------------------------------------------------------------- public API
    def global_state(self) -> Tensor:
        """The global state ``[B, state_dim]`` (float32) a centralised critic sees."""
        return self._state_from(self.observe())

    def _observe_all(self) -> tuple[Tensor, Tensor]:
        obs = self.observe()
        return obs, self._state_from(obs)

    def reset(self, seed: int | None = None) -> tuple[Tensor, Tensor]:
        """Start a new episode in every copy: ``(obs [B,N,obs_dim], state [B,state_dim])``."""
        if seed is not None:
            self.generator.manual_seed(seed)
        self._reset_copies(self._all)
        self.t.zero_()
        self._ended.zero_()
        self._last_terminated.zero_()
        self._last_truncated.zero_()
        return self._observe_all()

    def step(self, actions: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor, dict[str, Any]]:
        """Step every copy: ``(obs, state, rewards [B,N], terminated [B], truncated [B], info)``.

        ``rewards`` are the local per-agent rewards; ``rewards.sum(-1)`` is the global
        reward.  What happens to copies whose episode ended is set by ``autoreset_mode``.
        """
        rewards, terminated, truncated, info = self._transition(actions)
        obs, state = self._observe_all()
        return obs, state, rewards, terminated, truncated, info

    def step_rewards(self, actions: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """:meth:`step` without the observations: ``(rewards, terminated, truncated)``.
        For callers that never look at them (discovery's rollouts under uniform play), where
        observing can cost more than the step itself (bcn's at 100 robots: 1.7x)."""
        rewards, terminated, truncated, _ = self._transition(actions)
        return rewards, terminated, truncated

    def _transition(self, actions: Tensor) -> tuple[Tensor, Tensor, Tensor, dict[str, Any]]:
        actions = self._checked_actions(actions)
        info: dict[str, Any] = {}
        if self.autoreset_mode == "next_step":
            pending = self._ended  # replaced below, never written in place
            live = ~pending
            rewards, terminated = self._advance(actions, live)
            terminated = terminated & live
            self.t += live
            truncated = (self.t >= self.episode_limit) & ~terminated & live
            if bool(pending.any()):
                self._reset_copies(pending)
                self.t.masked_fill_(pending, 0)
            self._ended = terminated | truncated
        elif self.autoreset_mode == "same_step":
            rewards, terminated = self._advance(actions, self._all)
            self.t += 1
            truncated = (self.t >= self.episode_limit) & ~terminated
            ended = terminated | truncated
            if bool(ended.any()):
                info["final_obs"], info["final_state"] = self._observe_all()
                info["final_mask"] = ended
                self._reset_copies(ended)
                self.t.masked_fill_(ended, 0)
        else:
            live = ~self._ended
            rewards, terminated = self._advance(actions, live)
            self.t += live
            terminated = torch.where(live, terminated, self._last_terminated)
            truncated = torch.where(live, (self.t >= self.episode_limit) & ~terminated, self._last_truncated)
            self._last_terminated, self._last_truncated = terminated, truncated
            self._ended = terminated | truncated
        return rewards, terminated, truncated, info

    @property
    def ended(self) -> Tensor:
        """``[B]`` bool: copies whose episode has ended and that have not restarted yet (in
        ``next_step`` mode until the next step, in ``disabled`` mode until :meth:`reset`)."""
        return self._ended.clone()

    def snapshot(self, rows: Tensor | None = None) -> dict[str, Tensor]:
        """Clones of the state of the copies ``rows`` (default all), copies on axis 0:
        everything :meth:`restore` needs to continue them exactly, episode clocks included."""
        if self.copy_state is None:
            raise InvalidInput(
                f"{self.name}: this environment does not declare its copy_state, so its "
                "copies cannot be saved and restored (needed by --mode rollout)"
            )
        rows = torch.arange(self.num_envs, device=self.device) if rows is None else rows
        snap = {name: getattr(self, name).index_select(0, rows).clone() for name in CLOCKS}
        for name, axis in self.copy_state.items():
            snap[name] = getattr(self, name).index_select(axis, rows).movedim(axis, 0).clone()
        return snap

    def restore(self, snap: dict[str, Tensor]) -> None:
        """Put every copy in the state of the matching row of ``snap`` (from :meth:`snapshot`
        of an env of the same task, with as many rows as this env has copies)."""
        rows = {int(v.shape[0]) for v in snap.values()}
        if rows != {self.num_envs} or set(snap) != {*CLOCKS, *self.copy_state}:
            raise InvalidInput(
                f"{self.name}: a snapshot of {sorted(rows)} copies with fields {sorted(snap)} "
                f"does not fit this env of {self.num_envs} copies"
            )
        for name in CLOCKS:
            setattr(self, name, snap[name].clone())
        for name, axis in self.copy_state.items():
            setattr(self, name, snap[name].movedim(0, axis).clone().contiguous())

    @property
    def continuous(self) -> bool:
        """Whether actions are vectors of ``action_dim`` numbers rather than integers."""
        return self.action_dim > 0

    def action_text(self) -> str:
        """The action space in words, for listings and errors."""
        if self.continuous:
            b = self.action_bound
            return f"continuous, {self.action_dim} per agent in [{-b:g}, {b:g}]"
        return f"{self.n_actions} discrete"

    def random_actions(self, generator: torch.Generator | None = None) -> Tensor:
        """Uniform random actions from ``generator`` (default: the env's): ``[B, N]`` int64,
        or ``[B, N, action_dim]`` float32 uniform in the bounds where actions are continuous."""
        generator = generator or self.generator
        shape = (self.num_envs, self.n_agents)
        if self.continuous:
            return self.uniform_actions(shape, generator)
        return torch.randint(0, self.n_actions, shape, generator=generator, device=generator.device).to(
            self.device
        )

    def uniform_actions(self, shape: tuple[int, ...], generator: torch.Generator) -> Tensor:
        """Continuous actions ``[*shape, action_dim]`` uniform in the bounds, drawn where
        ``generator`` lives (one stream on any device) and put on the env's device."""
        u = torch.rand(*shape, self.action_dim, generator=generator, device=generator.device)
        return ((2 * u - 1) * self.action_bound).to(self.device)

    def _checked_actions(self, actions: Tensor) -> Tensor:
        """``actions`` as :meth:`_advance` takes them, or one clear error."""
        if not self.continuous:
            return self._checked_discrete(actions)
        expected = (self.num_envs, self.n_agents, self.action_dim)
        if tuple(actions.shape) != expected or not actions.is_floating_point():
            raise InvalidInput(
                f"{self.name}: continuous actions must be a float tensor of shape {list(expected)}, "
                f"got {actions.dtype} {list(actions.shape)}"
            )
        if not bool(torch.isfinite(actions).all()):
            raise InvalidInput(f"{self.name}: actions must be finite numbers, got NaN or infinity")
        return actions.float().clamp(-self.action_bound, self.action_bound)

    def _checked_discrete(self, actions: Tensor) -> Tensor:
        expected = (self.num_envs, self.n_agents)
        if tuple(actions.shape) != expected or actions.dtype != torch.long:
            raise InvalidInput(
                f"{self.name}: actions must be an int64 tensor of shape {list(expected)}, "
                f"got {actions.dtype} {list(actions.shape)}"
            )
        low, high = torch.aminmax(actions)
        if int(low) < 0 or int(high) >= self.n_actions:
            raise InvalidInput(
                f"{self.name}: actions must lie in 0..{self.n_actions - 1}, "
                f"got values in {int(low)}..{int(high)}"
            )
        return actions
