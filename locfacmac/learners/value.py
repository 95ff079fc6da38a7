"""The value-based learner: IQL, VDN, QMIX and LOMAQ (ARCHITECTURE.md, "Algorithms").

Recurrent per-agent Q-networks Q_i(tau_i, a_i) and block mixers Q_J = F_J(s, {Q_i}_{i in
N_kappa(J)}).  The loss is ``E[sum_J (y_J - Q_J)^2]`` with y_J the TD(lambda) return of the
block's summed local rewards, bootstrapped with double Q: the online nets choose the next
actions, the target nets and target mixers value them (paper Section IV-A; LOMAQ).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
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
    td_targets,
)
from locfacmac.networks import make_agents


@dataclass(frozen=True)
class ValueConfig(LearnerConfig):
    """The value learner reads only the common settings; ``critic_lr`` trains its agent nets
    and mixers together."""


class ValueLearner:
    """Epsilon-greedy agents over Q-networks, trained through the block mixers."""

    def __init__(self, task: TaskSpec, config: ValueConfig) -> None:
        self.task, self.config = task, config
        self.inputs = task.inputs(config.agent_id, config.time_input)
        self.time_limit = task.episode_limit if self.inputs.time_dim else 0  # see td_targets
        self.policy = make_agents(
            config.agent_net,
            task.n_agents,
            self.inputs.dim,
            task.n_actions,
            config.hidden,
            config.share_params,
            self.inputs.id_at,
        )
        self.mixer = block_mixers(task, self.inputs, config)
        self.policy.to(config.device), self.mixer.to(config.device)
        self.nets = TrainedNets(
            {"policy": self.policy, "mixer": self.mixer},
            optimiser_name="optimiser",
            kind=config.optimiser,
            lr=config.critic_lr,
            clip=config.grad_norm_clip,
            target_rate=config.target_update_rate,
        )
        self.member = membership(task.blocks, task.n_agents).to(config.device)  # [N, K]

    def update(self, batch: EpisodeBatch, generator: torch.Generator) -> dict[str, float]:
        c = self.config
        steps = Steps.of(batch.mask)
        inputs = self.inputs.episodes(
            batch.obs, batch.actions, batch.start, batch.prev_action
        )  # [B, T+1, N, in]
        states = mixer_states(self.inputs, batch, c.mixer_reads)  # [B, T+1, S] or [B, T+1, N, D]
        q_all = self.policy.unroll(inputs, batch.input_lengths)  # [B, T+1, N, A]
        actions = steps.rows(batch.actions, steps.taken_flat)  # [V, N]
        chosen = steps.rows(q_all, steps.taken).gather(-1, actions[..., None]).squeeze(-1)  # [V, N]
        q_blocks = self.mixer(chosen, steps.rows(states, steps.taken))  # [V, K]
        targets = steps.rows(self.targets(batch, steps, inputs, q_all.detach()), steps.taken_flat)
        critic_loss = self.nets.step(
            block_td_loss(q_blocks, targets, c.optimistic_weight, loss_weights(batch, steps)), "the TD loss"
        )
        self.nets.follow()
        return {"critic_loss": critic_loss, "q_mean": float(q_blocks.detach().mean())}

    @torch.no_grad()
    def targets(self, batch: EpisodeBatch, steps: Steps, inputs: Tensor, q_online: Tensor) -> Tensor:
        """Per-block TD(lambda) targets ``[B, T, K]`` with double-Q bootstrap values."""
        target = self.nets.targets
        greedy = steps.rows(q_online, steps.reached).argmax(-1, keepdim=True)  # [R, N, 1]
        q_target = steps.rows(target["policy"].unroll(inputs, batch.input_lengths), steps.reached)
        q_next = q_target.gather(-1, greedy).squeeze(-1)  # [R, N]
        states = steps.rows(mixer_states(self.inputs, batch, self.config.mixer_reads), steps.reached)
        values = steps.padded(target["mixer"](q_next, states))  # [B, T+1, K]
        return td_targets(batch, values, self.member, self.config, self.time_limit)

    def modules(self) -> dict[str, torch.nn.Module]:
        return self.nets.modules()

    def optimisers(self) -> dict[str, torch.optim.Optimizer]:
        return self.nets.optimisers()
