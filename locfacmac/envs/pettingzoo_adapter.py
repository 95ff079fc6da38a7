"""A PettingZoo ``ParallelEnv`` over one copy of any registered environment.

Needs the optional ``pettingzoo`` package (``pip install 'locfacmac[test]'``).  Agents
are named ``agent_0 .. agent_{N-1}``; all of them end together when the episode ends.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from locfacmac.envs.registry import make_env

try:
    from gymnasium import spaces
    from pettingzoo import ParallelEnv
except ImportError as error:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "the PettingZoo adapter needs pettingzoo: pip install 'locfacmac[test]' or pip install pettingzoo"
    ) from error


class PettingZooEnv(ParallelEnv):
    """One copy of ``make_env(name, **overrides)`` speaking the PettingZoo parallel API."""

    def __init__(self, name: str, seed: int = 0, render_mode: str | None = None, **overrides: Any):
        self.env = make_env(name, num_envs=1, seed=seed, autoreset_mode="disabled", **overrides)
        self.metadata = {"name": f"locfacmac_{name}", "render_modes": ["rgb_array"]}
        self.render_mode = render_mode
        self.possible_agents = [f"agent_{i}" for i in range(self.env.n_agents)]
        self.agents: list[str] = []
        box = dict(low=-np.inf, high=np.inf, dtype=np.float32)
        self.observation_spaces = {
            a: spaces.Box(shape=(self.env.obs_dim,), **box) for a in self.possible_agents
        }
        env = self.env
        if env.continuous:
            b = env.action_bound
            space = spaces.Box(low=-b, high=b, shape=(env.action_dim,), dtype=np.float32)
        else:
            space = spaces.Discrete(env.n_actions)
        self.action_spaces = {a: space for a in self.possible_agents}
        self.state_space = spaces.Box(shape=(self.env.state_dim,), **box)
        self._state = np.zeros(self.env.state_dim, dtype=np.float32)

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, state = self.env.reset(seed=seed)
        self.agents = list(self.possible_agents)
        self._state = state[0].numpy()
        return self._per_agent(obs[0]), {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]):
        env = self.env
        shape, dtype = ((env.action_dim,), torch.float32) if env.continuous else ((), torch.long)
        chosen = torch.zeros(1, env.n_agents, *shape, dtype=dtype)
        for i, agent in enumerate(self.possible_agents):
            if agent in actions:
                chosen[0, i] = torch.as_tensor(np.asarray(actions[agent]), dtype=chosen.dtype).reshape(
                    chosen.shape[2:]
                )
        obs, state, rewards, terminated, truncated, _ = self.env.step(chosen)
        live = self.agents
        self._state = state[0].numpy()
        term, trunc = bool(terminated[0]), bool(truncated[0])
        observations = {a: o for a, o in self._per_agent(obs[0]).items() if a in live}
        reward = {a: float(rewards[0, i]) for i, a in enumerate(self.possible_agents) if a in live}
        if term or trunc:
            self.agents = []
        return (
            observations,
            reward,
            {a: term for a in live},
            {a: trunc for a in live},
            {a: {} for a in live},
        )

    def state(self) -> np.ndarray:
        return self._state

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return self.env.render_frame(0)
        return None

    def close(self) -> None:
        pass

    def _per_agent(self, obs: torch.Tensor) -> dict[str, np.ndarray]:
        array = obs.numpy().astype(np.float32)
        return {a: array[i] for i, a in enumerate(self.possible_agents)}
