"""Running an environment under a policy: episode statistics and rendered episodes.

A *policy* here is any callable ``policy(obs [B,N,obs_dim]) -> actions [B,N]``; the
default is uniform random actions from the environment's generator.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from groundwork.progress import progress
from locfacmac.envs.base import VecEnv
from locfacmac.envs.drawing import write_gif

Policy = Callable[[Tensor], Tensor]


@dataclass(frozen=True)
class RolloutStats:
    """What ``steps`` batched steps of a policy produced."""

    steps: int
    env_steps: int  # steps * num_envs
    episodes: int  # episodes that ended
    mean_return: float  # mean global return of the episodes that ended (nan if none)
    mean_length: float
    env_steps_per_s: float


def run_policy(env: VecEnv, steps: int, policy: Policy | None = None) -> RolloutStats:
    """Step ``env`` (with autoreset) ``steps`` times and summarise the finished episodes."""
    act = policy or (lambda obs: env.random_actions())
    obs, _ = env.reset()
    running = torch.zeros(env.num_envs)
    lengths = torch.zeros(env.num_envs, dtype=torch.long)
    returns: list[float] = []
    finished_lengths: list[int] = []
    start = time.perf_counter()
    for _ in range(steps):
        obs, _, rewards, terminated, truncated, _ = env.step(act(obs))
        running += rewards.sum(-1)
        lengths += 1
        ended = terminated | truncated
        if bool(ended.any()):
            returns += running[ended].tolist()
            finished_lengths += lengths[ended].tolist()
            if env.autoreset_mode == "next_step":
                # the next step only restarts these copies; it is not part of an episode
                lengths[ended] = -1
            else:
                lengths[ended] = 0
            running[ended] = 0.0
    elapsed = time.perf_counter() - start
    return RolloutStats(
        steps=steps,
        env_steps=steps * env.num_envs,
        episodes=len(returns),
        mean_return=float(np.mean(returns)) if returns else float("nan"),
        mean_length=float(np.mean(finished_lengths)) if finished_lengths else float("nan"),
        env_steps_per_s=steps * env.num_envs / max(elapsed, 1e-9),
    )


def render_episode(
    env: VecEnv,
    out: str | Path,
    *,
    max_frames: int = 60,
    policy: Policy | None = None,
    fps: float = 8.0,
    show_progress: bool = True,
) -> Path:
    """Play one episode of copy 0 (up to ``max_frames`` frames) and write it as a GIF."""
    act = policy or (lambda obs: env.random_actions())
    obs, _ = env.reset()
    frames = [env.render_frame(0)]
    for _ in progress(range(max_frames - 1), desc=f"render {env.name}", enabled=show_progress):
        obs, _, _, terminated, truncated, _ = env.step(act(obs))
        frames.append(env.render_frame(0))
        if bool(terminated[0] | truncated[0]):
            break
    return write_gif(frames, out, fps=fps)
