"""The environment registry: ``name -> (config class, implementation)``, and ``make_env``."""

from __future__ import annotations

from typing import Any

import torch

from groundwork.configs import config_from_overrides, lookup, positive_int
from groundwork.errors import InvalidInput
from locfacmac.envs import bcn, hallway, multi_cartpole
from locfacmac.envs.base import VecEnv
from locfacmac.envs.bcn import BCN, BCNConfig
from locfacmac.envs.external import FORMS, external_spec, plugins
from locfacmac.envs.hallway import Hallway, HallwayConfig
from locfacmac.envs.multi_cartpole import MultiCartPole, MultiCartPoleConfig
from locfacmac.envs.spec import EnvSpec

ENVS: dict[str, EnvSpec] = {
    spec.name: spec
    for spec in (
        EnvSpec("hallway", HallwayConfig, Hallway, "group hallway: groups must reach the goal together",
                hallway.TRAIN_DEFAULTS, hallway.DISCOVER_DEFAULTS, hallway.reference_policy, hallway.TUNED_DEFAULTS),
        EnvSpec("multi_cartpole", MultiCartPoleConfig, MultiCartPole, "cart-poles on one track joined by springs",
                multi_cartpole.TRAIN_DEFAULTS, multi_cartpole.DISCOVER_DEFAULTS, multi_cartpole.reference_policy, multi_cartpole.TUNED_DEFAULTS),
        EnvSpec("bcn", BCNConfig, BCN, "bounded cooperative navigation: robots in overlapping regions cover landmarks",
                bcn.TRAIN_DEFAULTS, {}, bcn.reference_policy, bcn.TUNED_DEFAULTS),
    )
}  # fmt: skip


def env_spec(name: str) -> EnvSpec:
    """The registry entry for ``name``: a built-in env, or one named as
    ``locfacmac.envs.external`` describes; an unknown name is an error listing both."""
    if isinstance(name, str) and name not in ENVS:
        found = external_spec(name)
        if found is not None:
            return found
        raise InvalidInput(
            f"unknown environment {name!r}; built in are {', '.join(ENVS)}, and others are named {FORMS}"
            + (f" or by an installed plugin ({', '.join(plugins())})" if plugins() else "")
        )
    return lookup(ENVS, name, "environment")


def env_config(name: str, **overrides: Any) -> Any:
    """The validated config of environment ``name`` with ``overrides`` applied."""
    spec = env_spec(name)
    if spec.settings is not None:
        return spec.settings(overrides)
    return config_from_overrides(spec.config_class, overrides, name)


def has_continuous_actions(name: str, **overrides: Any) -> bool:
    """Whether env ``name`` with ``overrides`` takes continuous actions: read from a
    built-in env's ``actions`` setting, asked of one built copy of any other (an external
    env may say so in a setting of its own, as VMAS's ``continuous_actions``)."""
    if name in ENVS:
        return getattr(env_config(name, **overrides), "actions", "discrete") == "continuous"
    return make_env(name, num_envs=1, **overrides).continuous


def make_env(
    name: str,
    num_envs: int = 1,
    seed: int = 0,
    *,
    device: str | torch.device = "cpu",
    autoreset_mode: str = "next_step",
    **overrides: Any,
) -> VecEnv:
    """Build ``num_envs`` copies of environment ``name``; ``overrides`` change its config.

    >>> env = make_env("hallway", num_envs=8, seed=0, groups=[[0, 1], [2, 3, 4]])
    >>> env.n_agents
    5
    """
    positive_int(name, "num_envs", num_envs)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise InvalidInput(f"{name}: seed must be an integer, got {seed!r}")
    config = env_config(name, **overrides)
    return env_spec(name).env_class(config, num_envs, seed, device=device, autoreset_mode=autoreset_mode)
