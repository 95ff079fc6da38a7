"""The typed config of one training run; its defaults are the paper's table (Section V-B).

Three settings differ per environment in the paper's table (epsilon anneal time, batch
size and the critic/mixer learning rate); they default to ``None`` here and
:func:`resolve_train_config` fills them from :data:`PAPER_DEFAULTS`.  The partition and
kappa of the baselines are fixed by their algorithm (see ``locfacmac.algorithms``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from groundwork.configs import config_from_overrides, is_real, nonnegative_float, positive_float, positive_int
from groundwork.errors import InvalidInput
from locfacmac.algorithms import algorithm
from locfacmac.envs.registry import env_config

# epsilon anneal time, batch size (episodes) and critic/mixer learning rate per env
PAPER_DEFAULTS: dict[str, dict[str, Any]] = {
    "hallway": {"epsilon_anneal_steps": 100_000, "batch_size": 64, "critic_lr": 0.0005},
    "multi_cartpole": {"epsilon_anneal_steps": 20_000, "batch_size": 128, "critic_lr": 0.008},
    "bcn": {"epsilon_anneal_steps": 100_000, "batch_size": 128, "critic_lr": 0.0005},
}
OPTIMISERS = ("adam", "rmsprop")


@dataclass(frozen=True)
class TrainConfig:
    """Everything that decides a training run's result (timing aside)."""

    env: str = "hallway"
    env_args: dict[str, Any] = field(default_factory=dict)
    alg: str = "locfacmac"
    # a partition SPEC: JSON file, file.json#N, single, singletons, groups, true;
    # "auto" is groups where the env has reward groups, singletons otherwise
    partition: str = "auto"
    graph: str | None = None  # dependency graph file; None: the env's true_graph()
    kappa: int | None = None  # hop radius; None: the paper's 1 (0 for iql)
    steps: int = 200_000  # env steps (summed over parallel copies)
    seed: int = 0
    num_envs: int = 8  # episodes collected side by side per iteration
    threads: int = (
        2  # torch CPU threads: 2 is where these small nets stop gaining; results repeat for a fixed count
    )

    gamma: float = 0.99
    td_lambda: float = 0.2
    # soft update after every learner update; None: the table's 0.5 for the actor-critic
    # learner, 0.01 for the value learner (its Q-values diverged at 0.5, see resolve_train_config)
    target_update_rate: float | None = None
    epsilon_start: float = 1.0
    epsilon_finish: float = 0.05
    epsilon_anneal_steps: int | None = None
    batch_size: int | None = None  # episodes per update
    critic_lr: float | None = None  # critic and mixer (value learner: agent nets and mixer)
    actor_lr: float = 0.0025
    optimiser: str = "adam"
    grad_norm_clip: float = 10.0
    buffer_episodes: int = 5000
    updates_per_iteration: int = 1

    hidden: int = 64  # actor / agent Q-net GRU width
    critic_hidden: int = 64
    critic_last_action: bool = True  # critics see the last action too (FACMAC's obs_last_action)
    mixing_embed: int = 32
    hypernet_embed: int = 64
    share_params: bool = False  # the paper shares nothing
    agent_id: bool = False  # append a one-hot agent id to agent inputs
    gumbel_temperature: float = 1.0
    actor_logit_reg: float = 0.001  # FACMAC's penalty on the actor's squared logits

    log_interval: int = 10_000  # env steps between metrics rows (each with a greedy test)
    test_episodes: int = 32
    checkpoint_interval: int = 50_000

    def validate(self) -> None:
        name = "train"
        spec = algorithm(self.alg)
        env_config(self.env, **self.env_args)
        if not isinstance(self.partition, str) or not self.partition:
            raise InvalidInput(f"{name}: partition must be a SPEC string, got {self.partition!r}")
        if spec.partition is not None and self.partition not in ("auto", spec.partition):
            raise InvalidInput(
                f"{self.alg} always uses the partition {spec.partition!r}; for other partitions use "
                f"{'locfacmac' if spec.learner == 'actor_critic' else 'lomaq'}"
            )
        if self.kappa is not None and (isinstance(self.kappa, bool) or not isinstance(self.kappa, int)
                                       or self.kappa < 0):  # fmt: skip
            raise InvalidInput(f"{name}: kappa must be a non-negative integer, got {self.kappa!r}")
        if spec.kappa is not None and self.kappa not in (None, spec.kappa):
            raise InvalidInput(f"{self.alg} always uses kappa {spec.kappa}, got {self.kappa}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise InvalidInput(f"{name}: seed must be an integer, got {self.seed!r}")
        for key in ("steps", "num_envs", "threads", "buffer_episodes", "updates_per_iteration", "hidden",
                    "critic_hidden", "mixing_embed", "hypernet_embed", "log_interval", "test_episodes",
                    "checkpoint_interval"):  # fmt: skip
            positive_int(name, key, getattr(self, key))
        for key in ("epsilon_anneal_steps", "batch_size"):
            if getattr(self, key) is not None:
                positive_int(name, key, getattr(self, key))
        for key in ("actor_lr", "grad_norm_clip", "gumbel_temperature"):
            positive_float(name, key, getattr(self, key))
        if self.critic_lr is not None:
            positive_float(name, "critic_lr", self.critic_lr)
        nonnegative_float(name, "actor_logit_reg", self.actor_logit_reg)
        for key in ("gamma", "td_lambda", "target_update_rate", "epsilon_start", "epsilon_finish"):
            value = getattr(self, key)
            if value is None and key == "target_update_rate":
                continue
            if not is_real(value) or not 0 <= value <= 1 or not math.isfinite(value):
                raise InvalidInput(f"{name}: {key} must be a number in [0, 1], got {value!r}")
        if self.target_update_rate == 0:
            raise InvalidInput(f"{name}: target_update_rate must be above 0, or the targets never move")
        if self.optimiser not in OPTIMISERS:
            raise InvalidInput(
                f"{name}: optimiser must be one of {', '.join(OPTIMISERS)}, got {self.optimiser!r}"
            )
        for key in ("share_params", "agent_id", "critic_last_action"):
            if not isinstance(getattr(self, key), bool):
                raise InvalidInput(f"{name}: {key} must be true or false, got {getattr(self, key)!r}")
        if self.graph is not None and not isinstance(self.graph, str):
            raise InvalidInput(f"{name}: graph must be a file path, got {self.graph!r}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def resolve_train_config(overrides: Mapping[str, Any]) -> TrainConfig:
    """A validated config with every ``None`` default filled in from the paper's table,
    the algorithm's fixed partition/kappa and the environment."""
    draft = config_from_overrides(TrainConfig, overrides, "train")
    spec = algorithm(draft.alg)
    filled: dict[str, Any] = {}
    for key, value in PAPER_DEFAULTS[draft.env].items():
        if getattr(draft, key) is None:
            filled[key] = value
    if draft.target_update_rate is None:
        # At the table's 0.5 the value learner's targets trail its online nets by about one
        # update and QMIX diverged (mean Q 318 against returns of at most 2 on a 2x2
        # hallway); 0.01 is a lag of about 100 updates, like PyMARL's QMIX.
        filled["target_update_rate"] = 0.5 if spec.learner == "actor_critic" else 0.01
    if draft.kappa is None:
        filled["kappa"] = spec.kappa if spec.kappa is not None else 1
    if spec.partition is not None:
        filled["partition"] = spec.partition
    elif draft.partition == "auto":
        has_groups = "groups" in {f.name for f in dataclasses.fields(env_config(draft.env, **draft.env_args))}
        filled["partition"] = "groups" if has_groups else "singletons"
    config = dataclasses.replace(draft, **filled)
    config.validate()
    return config
