"""The deterministic actor-critic learner for continuous actions (FACMAC's continuous code).

The actor-critic learner (``locfacmac.learners.actor_critic``) with its action
representation replaced, everything else shared: the same recurrent actors (here with a
tanh head scaled to the bounds, ``locfacmac.acting.bounded``), per-agent critics
Q_i(o_i, a_i) reading the action over its bound, the same block mixers over kappa-hop
neighbourhoods and TD(lambda) targets, and the policy gradient ``-E[sum_J Q_J(s, pi(tau))]``
flowing through the mixers of every block whose neighbourhood holds the agent.

* critics read a taken action as ``a / bound`` (in [-1, 1]);
* the actors give them ``tanh(out)``: deterministic, so no Gumbel noise and no
  straight-through estimator;
* targets are valued at the target actors' ``tanh(out)``, with TD3's target policy
  smoothing (clipped Gaussian noise) where ``target_noise`` is above 0.

Exploration is Gaussian noise added while acting (``locfacmac.acting``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from locfacmac.action_noise import gaussian_noise
from locfacmac.learners.actor_critic import ActorCriticConfig, ActorCriticLearner


@dataclass(frozen=True)
class DeterministicConfig(ActorCriticConfig):
    # target policy smoothing: std of the noise on the target actions (share of the bound)
    target_noise: float
    target_noise_clip: float


class DeterministicActorCriticLearner(ActorCriticLearner):
    """Deterministic actors on continuous actions; critics, mixers and losses as in the parent."""

    config: DeterministicConfig

    def actor_actions(self, out: Tensor, generator: torch.Generator) -> Tensor:
        return torch.tanh(out)

    def target_actions(self, out: Tensor, generator: torch.Generator | None) -> Tensor:
        actions = torch.tanh(out)
        c = self.config
        if c.target_noise > 0:
            noise = gaussian_noise(
                actions.shape, c.target_noise, c.target_noise_clip, generator, actions.device
            )
            actions = (actions + noise).clamp(-1.0, 1.0)
        return actions
