"""Greedy evaluation of a trained policy from ``final.pt``, ``best.pt`` or ``checkpoint.pt``."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from groundwork.intervals import mean_interval
from locfacmac.acting import AgentActor
from locfacmac.buffer import collect_episodes
from locfacmac.checkpoint import load_checkpoint
from locfacmac.envs import make_env
from locfacmac.envs.base import VecEnv
from locfacmac.envs.reference import reference_return
from locfacmac.learners import TaskSpec, build_learner
from locfacmac.train_config import TrainConfig, train_config_from_dict


@dataclass(frozen=True)
class TrainedPolicy:
    config: TrainConfig
    task: TaskSpec
    actor: AgentActor

    def make_env(self, num_envs: int, seed: int, autoreset_mode: str = "disabled") -> VecEnv:
        c = self.config
        return make_env(c.env, num_envs, seed, device=c.device, autoreset_mode=autoreset_mode, **c.env_args)


@dataclass(frozen=True)
class Evaluation:
    episodes: int
    mean: float
    low: float  # 95% confidence interval of the mean (Student t)
    high: float
    returns: tuple[float, ...]
    reference: float | None = None  # the env's reference policy's mean return

    @property
    def fraction_of_reference(self) -> float | None:
        return self.mean / self.reference if self.reference else None

    def describe(self) -> str:
        text = (
            f"greedy return over {self.episodes} episodes: {self.mean:.4g} "
            f"(95% CI {self.low:.4g} to {self.high:.4g})"
        )
        if self.reference:
            text += (
                f", {100 * self.fraction_of_reference:.1f}% of the reference policy's {self.reference:.4g}"
            )
        return text


def load_policy(path: str | Path, device: str = "cpu") -> TrainedPolicy:
    """The greedy policy stored in a training checkpoint, on ``device`` (whatever device it
    was trained on)."""
    saved = load_checkpoint(path)
    config = dataclasses.replace(train_config_from_dict(saved["config"], str(path)), device=device)
    config.validate()
    t = saved["task"]
    task = TaskSpec(
        **{
            **t,
            "blocks": tuple(map(tuple, t["blocks"])),
            "neighbourhoods": tuple(map(tuple, t["neighbourhoods"])),
        }
    )
    learner = build_learner(task, config)
    learner.policy.load_state_dict(saved["learner"]["policy"])
    return TrainedPolicy(config, task, AgentActor(learner.policy, learner.inputs))


def evaluate(path: str | Path, episodes: int, seed: int = 0, device: str = "cpu") -> Evaluation:
    """Mean global return of ``episodes`` greedy episodes, run side by side on ``device``."""
    policy = load_policy(path, device)
    env = policy.make_env(episodes, seed)
    policy.actor.reset(episodes)
    batch = collect_episodes(env, lambda obs, state, t: policy.actor(obs))
    returns = batch.rewards.sum((1, 2)).double().cpu().numpy()
    found = reference_return(policy.config.env, policy.config.env_args)
    return dataclasses.replace(summarise(returns), reference=found.mean if found is not None else None)


def summarise(returns: np.ndarray) -> Evaluation:
    m = mean_interval(returns)
    return Evaluation(m.n, m.mean, m.low, m.high, tuple(float(r) for r in returns))


def greedy_policy(policy: TrainedPolicy) -> Callable[[torch.Tensor], torch.Tensor]:
    """``obs -> actions`` for ``envs.rollout.render_episode`` (one episode, from a fresh GRU state)."""
    policy.actor.reset(1)
    return lambda obs: policy.actor(obs)
