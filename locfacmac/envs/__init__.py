"""Vectorised multi-agent environments: Hallway, coupled multi-cart-pole and bounded
cooperative navigation (paper Section V-A), all speaking torch tensors over ``B`` copies.

The contract is :class:`~locfacmac.envs.base.VecEnv`; build environments with
:func:`make_env`.
"""

from locfacmac.envs.base import AUTORESET_MODES, VecEnv
from locfacmac.envs.registry import ENVS, EnvSpec, env_config, env_spec, has_continuous_actions, make_env

__all__ = [
    "AUTORESET_MODES",
    "ENVS",
    "EnvSpec",
    "VecEnv",
    "env_config",
    "env_spec",
    "has_continuous_actions",
    "make_env",
]
