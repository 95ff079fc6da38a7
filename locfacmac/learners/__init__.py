"""The two learners every algorithm is a configuration of (see ``locfacmac.algorithms``)."""

from __future__ import annotations

from typing import Any

from locfacmac.algorithms import algorithm
from locfacmac.learners.actor_critic import ActorCriticLearner
from locfacmac.learners.common import TaskSpec
from locfacmac.learners.value import ValueLearner
from locfacmac.train_config import TrainConfig

Learner = ValueLearner | ActorCriticLearner
LEARNER_CLASSES: dict[str, type[ValueLearner] | type[ActorCriticLearner]] = {
    "value": ValueLearner,
    "actor_critic": ActorCriticLearner,
}


def build_learner(task: TaskSpec, config: TrainConfig) -> Learner:
    spec = algorithm(config.alg)
    return LEARNER_CLASSES[spec.learner](task, config, spec.mixer)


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


__all__ = ["ActorCriticLearner", "Learner", "TaskSpec", "ValueLearner", "build_learner", "learner_state",
           "load_learner_state"]  # fmt: skip
