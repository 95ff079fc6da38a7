"""The actor-critic learner: FACMAC with one block, Loc-FACMAC with many (paper Algorithm 1).

Per-agent recurrent actors pi_i(tau_i), per-agent critics Q_i(o_i, a_i) and block mixers
Q_J = F_J(s, {Q_i}_{i in N_kappa(J)}).  Two separate steps per update, each with its own
optimiser:

* critic and mixers: ``L = E[sum_J (y_J - Q_J)^2]``, y_J the TD(lambda) return of block J's
  summed local rewards, bootstrapped with the target critics and mixers at the target
  actors' greedy actions;
* actors: ``-E[sum_J Q_J(s, pi(tau))]`` with the current actors' actions drawn by
  straight-through Gumbel-softmax, so dQ_J/da flows back into every actor in N_kappa(J).
"""

from __future__ import annotations

import copy

import torch
import torch.nn.functional as F
from torch import Tensor

from locfacmac.buffer import EpisodeBatch
from locfacmac.learners.common import (
    Steps,
    TaskSpec,
    agent_inputs,
    apply_gradients,
    block_rewards,
    block_td_loss,
    make_optimiser,
    membership,
    soft_update,
    straight_through_gumbel,
)
from locfacmac.mixer import BlockMixers
from locfacmac.networks import AgentCritics, RecurrentAgents
from locfacmac.td import td_lambda_targets
from locfacmac.train_config import TrainConfig


class ActorCriticLearner:
    """Actors, critics and block mixers, with target copies of all three."""

    def __init__(self, task: TaskSpec, config: TrainConfig, mixer: str) -> None:
        self.task, self.config = task, config
        N, A = task.n_agents, task.n_actions
        self.policy = RecurrentAgents(
            N, task.input_dim(config.agent_id), A, config.hidden, config.share_params
        )
        critic_in = task.input_dim(config.agent_id) if config.critic_last_action else task.obs_dim
        self.critic = AgentCritics(N, critic_in, A, config.critic_hidden, config.share_params)
        self.mixer = BlockMixers(task.neighbourhoods, N, task.state_dim, mixer,
                                 config.mixing_embed, config.hypernet_embed)  # fmt: skip
        self.target_policy = copy.deepcopy(self.policy).requires_grad_(False)
        self.target_critic = copy.deepcopy(self.critic).requires_grad_(False)
        self.target_mixer = copy.deepcopy(self.mixer).requires_grad_(False)
        self.actor_params = list(self.policy.parameters())
        self.critic_params = [*self.critic.parameters(), *self.mixer.parameters()]
        self.actor_optimiser = make_optimiser(self.actor_params, config.optimiser, config.actor_lr)
        self.critic_optimiser = make_optimiser(self.critic_params, config.optimiser, config.critic_lr)
        self.member = membership(task.blocks, task.n_agents)  # [N, K]

    def update(self, batch: EpisodeBatch, generator: torch.Generator) -> dict[str, float]:
        c = self.config
        A = self.task.n_actions
        steps = Steps.of(batch.mask)
        inputs = agent_inputs(batch.obs, batch.actions, A, c.agent_id)  # [B, T+1, N, in]
        obs = steps.rows(self.critic_inputs(batch, inputs), steps.taken)  # [V, N, D]
        state = steps.rows(batch.state, steps.taken)  # [V, S]

        taken = F.one_hot(steps.rows(batch.actions, steps.taken_flat), A).to(obs.dtype)  # [V, N, A]
        q_blocks = self.mixer(self.critic(obs, taken), state)  # [V, K]
        targets = steps.rows(self.targets(batch, steps, inputs), steps.taken_flat)  # [V, K]
        loss = block_td_loss(q_blocks, targets)
        self.critic_optimiser.zero_grad(set_to_none=True)
        critic_loss = apply_gradients(loss, "the critic loss", self.critic_optimiser, self.critic_params,
                                      c.grad_norm_clip)  # fmt: skip

        logits = steps.rows(self.policy.unroll(inputs, batch.input_lengths), steps.taken)  # [V, N, A]
        actions = straight_through_gumbel(logits, c.gumbel_temperature, generator)
        objective = self.mixer(self.critic(obs, actions), state).sum(-1).mean()  # E[sum_J Q_J]
        actor_loss = -objective + c.actor_logit_reg * (logits**2).mean()
        self.actor_optimiser.zero_grad(set_to_none=True)
        actor_value = apply_gradients(actor_loss, "the actor loss", self.actor_optimiser, self.actor_params,
                                      c.grad_norm_clip)  # fmt: skip

        soft_update(self.target_policy, self.policy, c.target_update_rate)
        soft_update(self.target_critic, self.critic, c.target_update_rate)
        soft_update(self.target_mixer, self.mixer, c.target_update_rate)
        return {
            "critic_loss": critic_loss,
            "actor_loss": actor_value,
            "q_mean": float(q_blocks.detach().mean()),
        }

    @torch.no_grad()
    def targets(self, batch: EpisodeBatch, steps: Steps, inputs: Tensor) -> Tensor:
        """Per-block TD(lambda) targets ``[B, T, K]`` valued at the target actors' greedy actions."""
        logits = steps.rows(
            self.target_policy.unroll(inputs, batch.input_lengths), steps.reached
        )  # [R, N, A]
        greedy = F.one_hot(logits.argmax(-1), self.task.n_actions).to(logits.dtype)
        obs = steps.rows(self.critic_inputs(batch, inputs), steps.reached)
        state = steps.rows(batch.state, steps.reached)
        values = steps.padded(self.target_mixer(self.target_critic(obs, greedy), state))  # [B, T+1, K]
        rewards = block_rewards(batch.rewards, self.member)  # [B, T, K]
        c = self.config
        return td_lambda_targets(rewards, batch.terminated, batch.mask, values, c.gamma, c.td_lambda)

    def critic_inputs(self, batch: EpisodeBatch, inputs: Tensor) -> Tensor:
        """What a critic Q_i sees beside its action: the observation, and by default also the
        last action (and id) as the actor does, FACMAC's ``obs_last_action``.  Without it a
        critic cannot tell "wait, then go" from "go" in the Hallway: both states look alike."""
        return inputs if self.config.critic_last_action else batch.obs

    def modules(self) -> dict[str, torch.nn.Module]:
        return {"policy": self.policy, "critic": self.critic, "mixer": self.mixer,
                "target_policy": self.target_policy, "target_critic": self.target_critic,
                "target_mixer": self.target_mixer}  # fmt: skip

    def optimisers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor_optimiser": self.actor_optimiser, "critic_optimiser": self.critic_optimiser}
