"""The actor-critic learner: FACMAC with one block, Loc-FACMAC with many (paper Algorithm 1).

Per-agent recurrent actors pi_i(tau_i), per-agent critics Q_i(o_i, a_i) and block mixers
Q_J = F_J(s, {Q_i}_{i in N_kappa(J)}).  Two separate steps per update, each with its own
optimiser:

* critic and mixers: ``L = E[sum_J (y_J - Q_J)^2]``, y_J the TD(lambda) return of block J's
  summed local rewards, bootstrapped with the target critics and mixers at the target
  actors' greedy actions;
* actors: ``-E[sum_J Q_J(s, pi(tau))]`` with the current actors' actions drawn by
  straight-through Gumbel-softmax, so dQ_J/da flows back into every actor in N_kappa(J).

How actions are represented (what the critics read of a taken action, what the actors
give them, what the targets are valued at) is three methods; the deterministic learner
for continuous actions (``locfacmac.learners.deterministic``) replaces the last two, and
the first follows ``InputSpec.encoded``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor

from locfacmac.buffer import EpisodeBatch
from locfacmac.learners.common import (
    LearnerConfig,
    Steps,
    TaskSpec,
    TrainedNets,
    block_mixers,
    block_td_loss,
    loss_weights,
    membership,
    mixer_states,
    optimiser_steps,
    straight_through_gumbel,
    td_targets,
    weighted_mean,
)
from locfacmac.networks import AgentCritics, agent_rows, make_agents


@dataclass(frozen=True)
class ActorCriticConfig(LearnerConfig):
    actor_lr: float
    critic_hidden: int
    critic_last_action: bool  # critics see the last action (and id) as the actors do
    gumbel_temperature: float
    actor_logit_reg: float  # FACMAC's penalty on the actor's squared logits (outputs, before any tanh)
    policy_delay: int  # critic steps per actor step (TD3's delayed policy updates); 1: every update


class ActorCriticLearner:
    """Actors, critics and block mixers, with target copies of all three."""

    def __init__(self, task: TaskSpec, config: ActorCriticConfig) -> None:
        self.task, self.config = task, config
        N, A = task.n_agents, task.action_width
        self.inputs = task.inputs(config.agent_id, config.time_input)
        self.time_limit = task.episode_limit if self.inputs.time_dim else 0  # see td_targets
        ids = self.inputs.id_at
        self.policy = make_agents(
            config.agent_net, N, self.inputs.dim, A, config.hidden, config.share_params, ids
        )
        if config.critic_last_action:
            self.critic = AgentCritics(N, self.inputs.dim, A, config.critic_hidden, config.share_params, ids)
        else:
            critic_in = task.obs_dim + self.inputs.time_dim
            self.critic = AgentCritics(N, critic_in, A, config.critic_hidden, config.share_params)
        self.mixer = block_mixers(task, self.inputs, config)
        for net in (self.policy, self.critic, self.mixer):
            net.to(config.device)
        common = dict(
            kind=config.optimiser, clip=config.grad_norm_clip, target_rate=config.target_update_rate
        )
        self.actors = TrainedNets(
            {"policy": self.policy}, optimiser_name="actor_optimiser", lr=config.actor_lr, **common
        )
        self.critics = TrainedNets(
            {"critic": self.critic, "mixer": self.mixer},
            optimiser_name="critic_optimiser",
            lr=config.critic_lr,
            **common,
        )
        self.member = membership(task.blocks, task.n_agents).to(config.device)  # [N, K]

    def update(self, batch: EpisodeBatch, generator: torch.Generator) -> dict[str, float]:
        c = self.config
        steps = Steps.of(batch.mask)
        inputs = self.inputs.episodes(
            batch.obs, batch.actions, batch.start, batch.prev_action
        )  # [B, T+1, N, in]
        weights = loss_weights(batch, steps)  # None, or [V] 0/1 after the burn-in
        obs = steps.rows(self.critic_inputs(batch, inputs), steps.taken)  # [V, N, D]
        state = steps.rows(
            mixer_states(self.inputs, batch, c.mixer_reads), steps.taken
        )  # [V, S] or [V, N, D]

        taken = self.taken_actions(steps.rows(batch.actions, steps.taken_flat), obs.dtype)  # [V, N, A]
        q_blocks = self.mixer(self.critic(obs, taken), state)  # [V, K]
        targets = steps.rows(self.targets(batch, steps, inputs, generator), steps.taken_flat)  # [V, K]
        critic_loss = self.critics.step(
            block_td_loss(q_blocks, targets, c.optimistic_weight, weights), "the critic loss"
        )
        losses = {"critic_loss": critic_loss, "q_mean": float(q_blocks.detach().mean())}
        self.critics.follow()
        # The count is the critic optimiser's own, saved and restored with it, so a resumed
        # run steps its actors on the same updates as an uninterrupted one.
        if c.policy_delay > 1 and optimiser_steps(self.critics.optimiser) % c.policy_delay:
            return losses  # the actors wait for a critic that has moved since their last step

        logits = agent_rows(self.policy, inputs, batch.input_lengths, steps.taken)  # [V, N, A]
        actions = self.actor_actions(logits, generator)
        objective = weighted_mean(
            self.mixer(self.critic(obs, actions), state).sum(-1), weights
        )  # E[sum_J Q_J]
        losses["actor_loss"] = self.actors.step(
            -objective + c.actor_logit_reg * (logits**2).mean(), "the actor loss"
        )
        self.actors.follow()
        return losses

    def taken_actions(self, actions: Tensor, dtype: torch.dtype) -> Tensor:
        """What the critics read of the actions in the batch, as the actors read their last
        action: ``[V, N] -> [V, N, A]`` one-hot (``[V, N, D]`` over the bound, continuous)."""
        return self.inputs.encoded(actions, dtype)

    def actor_actions(self, out: Tensor, generator: torch.Generator) -> Tensor:
        """The current actors' actions as the critics read them, differentiable in ``out``."""
        return straight_through_gumbel(out, self.config.gumbel_temperature, generator)

    def target_actions(self, out: Tensor, generator: torch.Generator | None) -> Tensor:
        """The target actors' actions the targets are valued at: their greedy one-hot."""
        return F.one_hot(out.argmax(-1), self.task.n_actions).to(out.dtype)

    @torch.no_grad()
    def targets(
        self, batch: EpisodeBatch, steps: Steps, inputs: Tensor, generator: torch.Generator | None = None
    ) -> Tensor:
        """Per-block TD(lambda) targets ``[B, T, K]`` valued at the target actors' actions."""
        policy, critic, mixer = (
            self.actors.targets["policy"],
            self.critics.targets["critic"],
            self.critics.targets["mixer"],
        )
        logits = agent_rows(policy, inputs, batch.input_lengths, steps.reached)  # [R, N, A]
        chosen = self.target_actions(logits, generator)
        obs = steps.rows(self.critic_inputs(batch, inputs), steps.reached)
        state = steps.rows(mixer_states(self.inputs, batch, self.config.mixer_reads), steps.reached)
        values = steps.padded(mixer(critic(obs, chosen), state))  # [B, T+1, K]
        return td_targets(batch, values, self.member, self.config, self.time_limit)

    def critic_inputs(self, batch: EpisodeBatch, inputs: Tensor) -> Tensor:
        """What a critic Q_i sees beside its action: the observation, and by default also the
        last action (and id) as the actor does, FACMAC's ``obs_last_action``.  Without it a
        critic cannot tell "wait, then go" from "go" in the Hallway: both states look alike."""
        return inputs if self.config.critic_last_action else self.inputs.observations(batch.obs, batch.start)

    def modules(self) -> dict[str, torch.nn.Module]:
        return {**self.actors.modules(), **self.critics.modules()}

    def optimisers(self) -> dict[str, torch.optim.Optimizer]:
        return {**self.actors.optimisers(), **self.critics.optimisers()}
