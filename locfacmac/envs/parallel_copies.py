"""``B`` copies of any PettingZoo ``ParallelEnv`` behind the ``VecEnv`` contract.

The other direction from ``locfacmac.envs.pettingzoo_adapter``.  Named
``pettingzoo/MODULE.ENV`` (``locfacmac.envs.external``): the module holds a
``parallel_env`` factory, e.g. ``pettingzoo/mpe2.simple_spread_v4``; env settings are its
keyword arguments, besides this adapter's own ``episode_limit``.

- Agents are ``possible_agents`` in order.  Every agent needs a ``Discrete`` action space
  with the same number of actions, or every agent a flat ``Box`` of the same size (as
  MPE2's ``continuous_actions=True`` gives), and a ``Box`` observation space; observations
  are flattened and zero-padded to the widest.  Spaces are checked when the env is built.
- Continuous actions are given here as shares of each component's range, every one in
  [-1, 1] (-1 the Box's low end, +1 its high end), as the VMAS adapter takes them, so
  that one bound fits every env; a Box without finite bounds is refused.
- An agent that leaves before the others is masked from the step after: zero
  observation, zero reward, its actions ignored (``present`` says who is still in).  A copy's episode ends when its last agent leaves; the env's own
  truncation at the episode limit is the contract's truncation, anything earlier ends the
  episode as terminated.
- The global state is the env's ``state()`` where it has a ``state_space``, else all
  observations side by side; ``state="observations"`` asks for the latter anyway (an
  env's ``state()`` can cost as much as its step: MPE2's computes every observation again).
- The episode limit is the ``episode_limit`` setting, else the env's ``max_cycles`` or
  ``max_steps``.
- Each copy is reset with a seed drawn from the adapter's generator, so the adapter's seed
  decides every copy's episodes.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import Tensor

from groundwork.configs import positive_int
from groundwork.errors import InvalidInput
from locfacmac.envs.adapting import action_ranges, draw_seeds, external_entry, import_module
from locfacmac.envs.base import VecEnv

STATES = ("env", "observations")  # the global state: the env's state() where it has one, or all observations


class ParallelEnvCopies(VecEnv):
    """``num_envs`` copies made by ``make()``, each a PettingZoo ``ParallelEnv``."""

    name = "pettingzoo"

    def __init__(
        self,
        make: Callable[[], Any],
        num_envs: int,
        seed: int,
        *,
        name: str = "pettingzoo",
        episode_limit: int | None = None,
        state: str = "env",
        device: str | torch.device = "cpu",
        autoreset_mode: str = "next_step",
    ) -> None:
        super().__init__(num_envs, seed, device=device, autoreset_mode=autoreset_mode)
        self.name = name
        self.copies = [make() for _ in range(num_envs)]
        first = self.copies[0]
        self.agent_names = list(first.possible_agents)
        self.n_agents = len(self.agent_names)
        self._check_actions_spaces(first)
        self._obs_widths = self._check_observation_spaces(first)
        self.obs_dim = max(self._obs_widths)
        self.episode_limit = self._episode_limit(first, episode_limit)
        B, N = num_envs, self.n_agents
        # the copies speak numpy: rows are filled in numpy buffers, one tensor made per call
        self._obs = np.zeros((B, N, self.obs_dim), dtype=np.float32)
        self._present = np.zeros((B, N), dtype=bool)
        state_space = getattr(first, "state_space", None)
        if state not in STATES:
            raise InvalidInput(f"{name}: state must be one of {', '.join(STATES)}, got {state!r}")
        self._has_state = (
            state == "env" and state_space is not None and callable(getattr(first, "state", None))
        )
        self.state_dim = int(np.prod(state_space.shape)) if self._has_state else N * self.obs_dim
        self._state = np.zeros((B, self.state_dim), dtype=np.float32)
        self._reset_copies(self._all)

    # ------------------------------------------------------------------ spaces
    def _spaces(self, env: Any, kind: str, allowed: type) -> list[Any]:
        """Every agent's ``kind`` space, each an instance of ``allowed``."""
        found = [getattr(env, f"{kind}_space")(agent) for agent in self.agent_names]
        for agent, space in zip(self.agent_names, found):
            if not isinstance(space, allowed):
                raise InvalidInput(
                    f"{self.name}: agent {agent!r} has a {type(space).__name__} {kind} space; "
                    f"this adapter takes {allowed.__name__} {kind}s only"
                )
        return found

    def _check_actions_spaces(self, env: Any) -> None:
        """Discrete actions (``n_actions``, and the spaces' first action) or continuous ones
        (``action_dim``, and the ranges the shares map onto)."""
        from gymnasium import spaces

        found = {a: env.action_space(a) for a in self.agent_names}
        if all(isinstance(s, spaces.Box) for s in found.values()):
            self._action_mid, self._action_half = action_ranges(self.name, found)
            self.n_actions, self.action_dim = 0, int(self._action_mid.shape[1])
            return
        if not all(isinstance(s, spaces.Discrete) for s in found.values()):
            kinds = {a: type(s).__name__ for a, s in found.items()}
            raise InvalidInput(
                f"{self.name}: agents' action spaces are {kinds}; this adapter takes Discrete actions "
                "for every agent, or a Box for every agent"
            )
        counts = {a: (int(s.n), int(s.start)) for a, s in found.items()}
        if len(set(counts.values())) > 1:
            raise InvalidInput(
                f"{self.name}: agents differ in their actions ({counts}); the VecEnv contract has one "
                "Discrete(n) for every agent"
            )
        self.n_actions, self._action_start = next(iter(counts.values()))

    def _check_observation_spaces(self, env: Any) -> list[int]:
        from gymnasium import spaces

        return [int(np.prod(space.shape)) for space in self._spaces(env, "observation", spaces.Box)]

    def _episode_limit(self, env: Any, given: int | None) -> int:
        if given is None:
            inner = getattr(env, "unwrapped", env)
            given = getattr(inner, "max_cycles", None) or getattr(inner, "max_steps", None)
        if given is None:
            raise InvalidInput(
                f"{self.name}: the env has no max_cycles; say how long an episode lasts with "
                "--env-arg episode_limit=N"
            )
        return positive_int(self.name, "episode_limit", given)

    # ------------------------------------------------------------------ contract
    def _write_copy(self, i: int, observations: dict[str, Any]) -> None:
        env = self.copies[i]
        row = self._obs[i]
        row.fill(0.0)
        for j, agent in enumerate(self.agent_names):
            if agent in observations:  # those that left on this step too: their last sight
                flat = np.asarray(observations[agent], dtype=np.float32).reshape(-1)
                row[j, : flat.size] = flat
        self._present[i] = [a in env.agents for a in self.agent_names]
        if self._has_state:
            self._state[i] = np.asarray(env.state(), dtype=np.float32).reshape(-1)

    def _reset_copies(self, mask: Tensor) -> None:
        seeds = draw_seeds(self.generator, self.num_envs)
        for i in mask.nonzero().flatten().tolist():
            observations, _ = self.copies[i].reset(seed=seeds[i])
            self._write_copy(i, observations)

    def _advance(self, actions: Tensor, live: Tensor) -> tuple[Tensor, Tensor]:
        rewards = np.zeros((self.num_envs, self.n_agents), dtype=np.float32)
        terminated = np.zeros(self.num_envs, dtype=bool)
        if self.continuous:  # [B, N, D] shares in [-1, 1] onto each agent's Box
            chosen = list(self._action_mid + actions.cpu().numpy() * self._action_half)
        else:
            chosen = (actions + self._action_start).tolist()
        for i in live.nonzero().flatten().tolist():
            env = self.copies[i]
            step = {agent: chosen[i][j] for j, agent in enumerate(self.agent_names) if agent in env.agents}
            observations, reward, ended_here, cut, _ = env.step(step)
            rewards[i] = [reward.get(agent, 0.0) for agent in self.agent_names]
            self._write_copy(i, observations)
            if not env.agents:
                cut_at_limit = (
                    all(cut.get(a, False) for a in step) and int(self.t[i]) + 1 >= self.episode_limit
                )
                terminated[i] = any(ended_here.get(a, False) for a in step) or not cut_at_limit
        return torch.from_numpy(rewards).to(self.device), torch.from_numpy(terminated).to(self.device)

    @property
    def present(self) -> Tensor:
        """``[B, N]`` bool: agents still in their copy's episode."""
        return torch.from_numpy(self._present.copy()).to(self.device)

    def observe(self) -> Tensor:
        return torch.from_numpy(self._obs.copy()).to(self.device)

    def _state_from(self, obs: Tensor) -> Tensor:
        if self._has_state:
            return torch.from_numpy(self._state.copy()).to(self.device)
        return obs.reshape(self.num_envs, -1)

    def render_frame(self, index: int = 0) -> np.ndarray:
        env = self.copies[index]
        if getattr(env, "render_mode", None) != "rgb_array":
            raise InvalidInput(
                f"{self.name}: this env was not built with render_mode='rgb_array', so it cannot draw"
            )
        frame = env.render()
        return np.ascontiguousarray(np.asarray(frame, dtype=np.uint8)[..., :3])


def takes_keyword(factory: Callable[..., Any], keyword: str) -> bool:
    try:
        parameters = inspect.signature(factory).parameters.values()
    except (TypeError, ValueError):
        return False
    return any(p.name == keyword or p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters)


def pettingzoo_spec(name: str) -> Any:
    """The registry entry of ``pettingzoo/MODULE.ENV``."""
    module_name = name.removeprefix("pettingzoo/")
    if not module_name:
        raise InvalidInput(f"environment {name!r}: name the module, e.g. pettingzoo/mpe2.simple_spread_v4")
    import_module("pettingzoo", name, "the PettingZoo adapter needs it: pip install 'locfacmac[pettingzoo]'")
    module = import_module(module_name, name, "is the package that holds it installed?")
    factory = getattr(module, "parallel_env", None)
    if not callable(factory):
        raise InvalidInput(f"environment {name!r}: module {module_name!r} has no parallel_env factory")
    draws = takes_keyword(factory, "render_mode")

    def copies(
        *, num_envs: int, seed: int, episode_limit: int | None = None, state: str = "env", **settings: Any
    ) -> VecEnv:
        run = {k: settings.pop(k) for k in ("device", "autoreset_mode") if k in settings}
        if draws:
            settings.setdefault("render_mode", "rgb_array")
        return ParallelEnvCopies(
            lambda: factory(**settings),
            num_envs,
            seed,
            name=name,
            episode_limit=episode_limit,
            state=state,
            **run,
        )

    return external_entry(
        name, copies, f"{module_name}.parallel_env", module.__doc__, f"PettingZoo {module_name}"
    )
