"""Scripted reference policies: what a good controller scores on an environment.

Learning results are reported as a fraction of the reference (``test_fraction_of_reference``
in ``metrics.csv``, ``locfac evaluate``, the study report), so 0.9 means "90% of what a
hand-written controller does" rather than 90% of a bound nobody reaches.  Each
environment brings its own (``EnvSpec.reference``, written beside the env's rules):

- **hallway**: the maximum.  Group g arrives on step L + g (L the longest chain), each
  member waiting until exactly its distance is left; every group arrives alone and scores.
- **multi_cartpole**: per-cart LQR on the cart's own observation, pushing with the sign of
  the LQR force; it balances every pole for the whole episode (the maximum).
- **bcn**: each robot heads for its own region's landmark, taking the push whose one-step
  prediction lands nearest it.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from functools import lru_cache
from typing import Any

import torch
from torch import Tensor

from groundwork.intervals import MeanInterval, mean_interval
from locfacmac.envs.base import VecEnv
from locfacmac.envs.registry import env_spec, make_env

Policy = Callable[[Tensor], Tensor]
EPISODES = 256  # the episodes a reference return is measured on (one per copy)


def reference_policy(env: VecEnv) -> Policy | None:
    """The scripted reference of ``env``, or None where its environment brings none."""
    build = env_spec(env.name).reference
    return build(env) if build is not None else None


def episode_returns(env: VecEnv, policy: Policy, seed: int) -> Tensor:
    """Global returns ``[B]`` of one episode in each copy of ``env`` (autoreset disabled)."""
    obs, _ = env.reset(seed)
    total = torch.zeros(env.num_envs, device=env.device)
    for _ in range(env.episode_limit):
        obs, _, rewards, terminated, truncated, _ = env.step(policy(obs))
        total += rewards.sum(-1)
        if bool((terminated | truncated).all()):
            break
    return total


def reference_return(
    name: str, env_args: dict[str, Any] | None = None, *, episodes: int = EPISODES, seed: int = 0
) -> MeanInterval | None:
    """The reference's mean global return on ``name`` with ``env_args`` over ``episodes``
    episodes, with its 95% interval; None where the env has no reference.  Cached: every
    run of one process on the same env measures it once."""
    return _reference_return(name, json.dumps(env_args or {}, sort_keys=True), episodes, seed)


def random_return(
    name: str, env_args: dict[str, Any] | None = None, *, episodes: int = EPISODES, seed: int = 0
) -> MeanInterval:
    """Uniformly random play's mean global return, measured as :func:`reference_return` is."""
    env = make_env(name, num_envs=episodes, seed=seed, autoreset_mode="disabled", **(env_args or {}))
    return mean_interval(episode_returns(env, lambda obs: env.random_actions(), seed).double().numpy())


@lru_cache(maxsize=64)
def _reference_return(name: str, env_args: str, episodes: int, seed: int) -> MeanInterval | None:
    if env_spec(name).reference is None:
        return None
    env = make_env(name, num_envs=episodes, seed=seed, autoreset_mode="disabled", **json.loads(env_args))
    return mean_interval(episode_returns(env, reference_policy(env), seed).double().numpy())
