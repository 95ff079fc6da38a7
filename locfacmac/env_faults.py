"""Faults of the environment itself, named as the env's: it raised while stepping or
resetting, or handed back numbers that are not finite.

The user's env is their code: its traceback is kept (as the ``__cause__``) and one
:class:`EnvFailed` line says which env, where.  Non-finite values are caught where the
episodes are collected, by one ``isfinite`` of each tensor's sum over the whole batch
(under 1.3% of a collection, ``benchmarks/finite_check.py``), before they can reach a
loss and be blamed on the learner.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import torch
from torch import Tensor

from groundwork.errors import EnvFailed, InvalidInput
from locfacmac.envs.base import VecEnv

T = TypeVar("T")


def env_call(env: VecEnv, what: str, call: Callable[..., T], *args: object) -> T:
    """``call(*args)``, one of ``env``'s own steps or resets; an error of the env's is EnvFailed.

    Bad input (actions the env refuses, a setting it rejects) stays InvalidInput, and
    running out of memory stays what it is."""
    try:
        return call(*args)
    except (InvalidInput, MemoryError):
        raise
    except Exception as error:  # noqa: BLE001 - any error of the user's code is theirs to see
        first = str(error).splitlines()[0] if str(error) else ""
        raise EnvFailed(
            f"the env {env.name} raised in {what}: {type(error).__name__}{': ' + first if first else ''}",
            raised=True,
        ) from error


def check_finite(env: VecEnv, **tensors: Tensor) -> None:
    """EnvFailed naming the first non-finite value among ``tensors`` ``[B, T(+1), ...]``."""
    for name, values in tensors.items():
        # one pass that allocates nothing: NaN or inf anywhere makes the sum so (an
        # overflow of finite values can too, so the element check below decides)
        if bool(torch.isfinite(values.sum())) or bool(torch.isfinite(values).all()):
            continue
        copy, t, *rest = (int(i) for i in (~torch.isfinite(values)).nonzero()[0])
        bad = float(values[(copy, t, *rest)])
        # rewards[t] is what step t + 1 paid; observations[t] what step t showed (0: the reset)
        step = f"step {t + 1}" if name == "rewards" else ("the reset" if t == 0 else f"after step {t}")
        where = f"copy {copy}, {step}" + (f", agent {rest[0]}" if rest and name != "state" else "")
        raise EnvFailed(
            f"the env {env.name} returned {bad} in its {name} ({where} of an episode)", raised=False
        )
