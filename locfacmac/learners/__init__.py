"""The learners every algorithm is a configuration of, and their registry.

A learner is one module: a narrow config of the fields it reads (a subclass of
:class:`~locfacmac.learners.common.LearnerConfig`) and a class meeting the
:class:`~locfacmac.learners.protocol.Learner` protocol.  Adding one is that module and a
row of :data:`LEARNERS` (ARCHITECTURE.md, "Learners").
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from groundwork.configs import config_from_fields, lookup
from locfacmac.algorithms import algorithm
from locfacmac.learners.actor_critic import ActorCriticConfig, ActorCriticLearner
from locfacmac.learners.common import LearnerConfig, TaskSpec
from locfacmac.learners.deterministic import DeterministicActorCriticLearner, DeterministicConfig
from locfacmac.learners.on_policy import OnPolicyConfig, OnPolicyLearner
from locfacmac.learners.protocol import Learner
from locfacmac.learners.value import ValueConfig, ValueLearner
from locfacmac.mixer import OUTSIDE_BLOCKS


@dataclass(frozen=True)
class LearnerKind:
    """A registered learner: its config, its class, and the training settings whose default
    depends on it: ``train_defaults`` in every profile, ``tuned_defaults`` in the tuned one
    only, ``recipe_defaults`` over the recipe (``locfacmac.train_config``)."""

    config_class: type[LearnerConfig]
    learner_class: type
    train_defaults: Mapping[str, Any]
    tuned_defaults: Mapping[str, Any] = field(default_factory=dict)
    recipe_defaults: Mapping[str, Any] = field(default_factory=dict)


LEARNERS: dict[str, LearnerKind] = {
    # At the table's soft target rate of 0.5 the value learner's targets trail its online nets
    # by about one update and QMIX diverged (mean Q 318 against returns of at most 2 on a 2x2
    # hallway); 0.01 is a lag of about 100 updates, like PyMARL's QMIX.
    "value": LearnerKind(ValueConfig, ValueLearner, {"target_update_rate": 0.01}),
    # The actors, not an argmax, choose the actions, so the critics' mixers need not be
    # monotonic; with time inputs the signed mixer is what first got above "everyone walks"
    # on the 2 x 2 hallway (BENCHMARKS.md, "Learning").  The recipe's target is slower than
    # the paper's 0.5, as the deterministic learner's: on discrete VMAS navigation (seeds
    # 0-2, 540 s) 0.5, 0.15 and 0.1 each let greedy tests fall from about 0.9 per agent to
    # below random play on some seed, 0.05 on none (BENCHMARKS.md, "Learning out of the box").
    "actor_critic": LearnerKind(
        ActorCriticConfig,
        ActorCriticLearner,
        {"target_update_rate": 0.5},
        tuned_defaults={"monotonic_mixer": False},
        recipe_defaults={"target_update_rate": 0.05},
    ),
    # facmac and locfacmac where actions are continuous.  A slower target than the discrete
    # learner's: on 2 continuous carts (60k steps, seeds 0-2) rate 0.05 reached greedy
    # returns of 396 / 350 / 226 of 600, rate 0.5 274 / 120 / 410.  Monotonic mixers, unlike
    # the discrete actor-critic's: on continuous bcn 3 x 3 (seed 0, 40k steps) neither
    # learner left random play with signed ones, and Loc-FACMAC rose to 87 with monotonic
    # ones; multi_cartpole had measured monotonic mixers best too (BENCHMARKS.md).
    "deterministic": LearnerKind(
        DeterministicConfig,
        DeterministicActorCriticLearner,
        {"target_update_rate": 0.05},
        {"monotonic_mixer": True},
    ),
    # ippo, mappo and locppo.  Its loop is PPO's: one update of several passes on each
    # rollout, learned from once, so the recipe's replay settings (pieces, replay ratio) are
    # off; a rollout is 32 whole episodes, at the MAPPO paper's learning rate (5e-4, Yu et al.
    # 2022).
    "on_policy": LearnerKind(
        OnPolicyConfig,
        OnPolicyLearner,
        {"target_update_rate": 1.0},  # no target nets: the values bootstrap from themselves
        recipe_defaults={
            "chunk_len": 0,
            "updates_per_kstep": 0.0,
            "num_envs": 32,
            "actor_lr": 0.0005,
            "critic_lr": 0.0005,
        },
    ),
}
# The learner an algorithm's learner becomes where actions are continuous; the value
# learners need a finite argmax and have none (locfacmac.training.check_action_space), the
# on-policy learner draws either kind of action itself.
CONTINUOUS_LEARNERS = {"actor_critic": "deterministic", "on_policy": "on_policy"}


def learner_kind(name: str) -> LearnerKind:
    return lookup(LEARNERS, name, "learner")


def build_learner(task: TaskSpec, config: Any) -> Learner:
    """The learner of ``config.alg`` (a ``TrainConfig``), built from the fields it reads."""
    spec = algorithm(config.alg)
    kind = learner_kind(CONTINUOUS_LEARNERS[spec.learner] if task.continuous else spec.learner)
    mixer = spec.mixer
    if spec.mixer == "qmix" and config.monotonic_mixer is not True:
        mixer = "within_blocks" if config.monotonic_mixer == OUTSIDE_BLOCKS else "nonmonotonic"
    return kind.learner_class(task, config_from_fields(kind.config_class, config, mixer=mixer))


def learner_state(learner: Learner) -> dict[str, Any]:
    """Weights of every network (targets included) and optimiser states."""
    state = {name: m.state_dict() for name, m in learner.modules().items()}
    state.update({name: o.state_dict() for name, o in learner.optimisers().items()})
    return state


def load_learner_state(learner: Learner, state: dict[str, Any], weights_only: bool = False) -> None:
    for name, module in learner.modules().items():
        module.load_state_dict(state[name])
    if not weights_only:
        for name, optimiser in learner.optimisers().items():
            optimiser.load_state_dict(state[name])


__all__ = [
    "CONTINUOUS_LEARNERS",
    "LEARNERS",
    "ActorCriticLearner",
    "Learner",
    "LearnerKind",
    "TaskSpec",
    "ValueLearner",
    "build_learner",
    "learner_kind",
    "learner_state",
    "load_learner_state",
]
