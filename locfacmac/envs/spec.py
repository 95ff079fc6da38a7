"""``EnvSpec``, one entry of the environment registry: below the registry and the
entries of envs that are not built in (``locfacmac.envs.adapting``), which both make them."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from torch import Tensor

from locfacmac.envs.base import VecEnv


@dataclass(frozen=True)
class EnvSpec:
    """A registered environment.  ``train_defaults`` and ``discover_defaults`` are settings
    of ``locfac train`` and ``locfac discover`` that suit this env (the paper's per-env
    column, and what discovery measured), applied beneath whatever the user sets;
    ``tuned_defaults`` are the tuned profile's settings for it (``locfacmac.train_config``);
    ``reference`` builds its scripted reference policy (``locfacmac.envs.reference``).
    ``env_class`` is called as ``env_class(config, num_envs, seed, device=, autoreset_mode=)``;
    ``settings``, where given, makes the config from the user's settings instead of
    ``config_class`` (envs that are not built in, ``locfacmac.envs.adapting``)."""

    name: str
    config_class: type
    env_class: Callable[..., VecEnv]
    summary: str
    train_defaults: Mapping[str, Any] = field(default_factory=dict)
    discover_defaults: Mapping[str, Any] = field(default_factory=dict)
    reference: Callable[[VecEnv], Callable[[Tensor], Tensor]] | None = None
    tuned_defaults: Mapping[str, Any] = field(default_factory=dict)
    settings: Callable[[Mapping[str, Any]], Any] | None = None
