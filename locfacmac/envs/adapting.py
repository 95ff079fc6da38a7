"""What every environment that is not built in is made of, below the adapters and the
name lookup (``locfacmac.envs.external``), so that neither imports the other: seeds for
a wrapped library's own random state, the settings config, importing the user's module,
the ranges that continuous shares map onto, and the registry entry built from a factory,
its settings checked by building one copy.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from groundwork.errors import InvalidInput
from locfacmac.envs.base import VecEnv
from locfacmac.envs.spec import EnvSpec

# What building an env with settings it does not take raises (VMAS checks with assert).
SETTING_ERRORS = (TypeError, ValueError, KeyError, AssertionError)
SEED_RANGE = 2**31 - 1


def draw_seeds(generator: torch.Generator, n: int) -> list[int]:
    """``n`` seeds for a wrapped library's own random state, drawn from an adapter's
    generator: the adapter's seed, and a checkpoint of its generator, decide the episodes."""
    return torch.randint(0, SEED_RANGE, (n,), generator=generator).tolist()


def action_ranges(owner: str, spaces: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """The midpoints and half-widths, ``[N, D]`` float32 each, of every agent's flat Box
    action (one size for all; ``spaces`` maps agent names to them, in order).  The adapters
    take continuous actions as shares in [-1, 1] of each component's range, so that one
    bound fits every env: -1 is the low end, +1 the high end."""
    shapes = {agent: getattr(space, "shape", None) for agent, space in spaces.items()}
    if any(len(shape or ()) != 1 for shape in shapes.values()) or len(set(shapes.values())) != 1:
        raise InvalidInput(f"{owner}: agents need one flat Box action of the same size each, got {shapes}")
    low = np.stack([np.broadcast_to(np.asarray(s.low, np.float32), s.shape) for s in spaces.values()])
    high = np.stack([np.broadcast_to(np.asarray(s.high, np.float32), s.shape) for s in spaces.values()])
    bounded = (np.isfinite(low) & np.isfinite(high)).all(1)
    if not bounded.all():
        unbounded = list(spaces)[int(np.argmin(bounded))]
        raise InvalidInput(
            f"{owner}: agent {unbounded!r} has an unbounded Box action; continuous actions are "
            "shares of each component's range, so every bound must be finite"
        )
    return (high + low) / 2, (high - low) / 2


@dataclass(frozen=True)
class ExternalConfig:
    """The settings of an env that is not built in: passed through to it as keywords."""

    name: str
    settings: Mapping[str, Any] = field(default_factory=dict)


def import_module(module: str, owner: str, hint: str) -> Any:
    """``module`` imported, the current directory searched too; a missing one is one line."""
    here = os.getcwd()
    if here not in sys.path:
        sys.path.append(here)
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as error:
        missing = error.name or module
        raise InvalidInput(f"environment {owner!r}: no module named {missing!r} ({hint})") from None


def checked_env(env: Any, name: str, num_envs: int, made_by: str) -> VecEnv:
    """``env`` if it is a VecEnv of ``num_envs`` copies; renamed ``name`` so that every
    lookup by ``env.name`` (defaults, reference) finds this entry."""
    if not isinstance(env, VecEnv):
        raise InvalidInput(
            f"environment {name!r}: {made_by} returned a {type(env).__name__}, not a locfacmac.envs.VecEnv"
        )
    if env.num_envs != num_envs:
        raise InvalidInput(
            f"environment {name!r}: asked for {num_envs} copies, {made_by} made {env.num_envs}"
        )
    env.name = name
    return env


def build_with(
    name: str, build: Callable[..., Any], config: ExternalConfig, made_by: str, **run: Any
) -> VecEnv:
    """``build(**run, **settings)``, checked; settings it does not take are one line."""
    try:
        env = build(**run, **config.settings)
    except InvalidInput:
        raise
    except SETTING_ERRORS as error:
        raise InvalidInput(
            f"environment {name!r}: cannot be built with {dict(config.settings)}: {error}"
        ) from None
    return checked_env(env, name, run["num_envs"], made_by)


def external_entry(
    name: str, make: Callable[..., Any], made_by: str, doc: str | None, summary: str, **fields: Any
) -> Any:
    """The registry entry of an env that ``make(num_envs=, seed=, ..., **settings)`` builds:
    its settings checked once by building one copy, its summary the first line of ``doc``."""

    def build(config: ExternalConfig, num_envs: int, seed: int, **run: Any) -> VecEnv:
        return build_with(name, make, config, made_by, num_envs=num_envs, seed=seed, **run)

    lines = (doc or "").strip().splitlines()
    return EnvSpec(
        name,
        ExternalConfig,
        build,
        lines[0] if lines else summary,
        settings=settings_checker(name, build),
        **fields,
    )


def settings_checker(
    name: str, build: Callable[..., VecEnv]
) -> Callable[[Mapping[str, Any]], ExternalConfig]:
    """Settings made into a config, checked by building one copy (once per distinct set)."""
    checked: dict[str, ExternalConfig] = {}

    def check(settings: Mapping[str, Any]) -> ExternalConfig:
        if not isinstance(settings, Mapping):
            raise InvalidInput(f"{name}: expected a mapping of settings, got {settings!r}")
        key = repr(sorted(settings.items()))
        if key not in checked:
            config = ExternalConfig(name, dict(settings))
            build(config, 1, 0)
            checked[key] = config
        return checked[key]

    return check
