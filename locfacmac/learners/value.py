"""The value-based learner: IQL, VDN, QMIX and LOMAQ (DESIGN.md, "One idea, four algorithms").

Recurrent per-agent Q-networks Q_i(tau_i, a_i) and block mixers Q_J = F_J(s, {Q_i}_{i in
N_kappa(J)}).  The loss is ``E[sum_J (y_J - Q_J)^2]`` with y_J the TD(lambda) return of the
block's summed local rewards, bootstrapped with double Q: the online nets choose the next
actions, the target nets and target mixers value them (paper Section IV-A; LOMAQ).
"""

from __future__ import annotations

import copy

import torch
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
)
from locfacmac.mixer import BlockMixers
from locfacmac.networks import RecurrentAgents
from locfacmac.td import td_lambda_targets
from locfacmac.train_config import TrainConfig


class ValueLearner:
    """Epsilon-greedy agents over Q-networks, trained through the block mixers."""

    def __init__(self, task: TaskSpec, config: TrainConfig, mixer: str) -> None:
        self.task, self.config = task, config
        self.policy = RecurrentAgents(task.n_agents, task.input_dim(config.agent_id), task.n_actions,
                                      config.hidden, config.share_params)  # fmt: skip
        self.mixer = BlockMixers(task.neighbourhoods, task.n_agents, task.state_dim, mixer,
                                 config.mixing_embed, config.hypernet_embed)  # fmt: skip
        self.target_policy = copy.deepcopy(self.policy).requires_grad_(False)
        self.target_mixer = copy.deepcopy(self.mixer).requires_grad_(False)
        self.params = [*self.policy.parameters(), *self.mixer.parameters()]
        self.optimiser = make_optimiser(self.params, config.optimiser, config.critic_lr)
        self.member = membership(task.blocks, task.n_agents)  # [N, K]

    def update(self, batch: EpisodeBatch, generator: torch.Generator) -> dict[str, float]:
        c = self.config
        steps = Steps.of(batch.mask)
        inputs = agent_inputs(batch.obs, batch.actions, self.task.n_actions, c.agent_id)  # [B, T+1, N, in]
        q_all = self.policy.unroll(inputs, batch.input_lengths)  # [B, T+1, N, A]
        actions = steps.rows(batch.actions, steps.taken_flat)  # [V, N]
        chosen = steps.rows(q_all, steps.taken).gather(-1, actions[..., None]).squeeze(-1)  # [V, N]
        q_blocks = self.mixer(chosen, steps.rows(batch.state, steps.taken))  # [V, K]
        targets = steps.rows(self.targets(batch, steps, inputs, q_all.detach()), steps.taken_flat)
        loss = block_td_loss(q_blocks, targets)
        self.optimiser.zero_grad(set_to_none=True)
        critic_loss = apply_gradients(loss, "the TD loss", self.optimiser, self.params, c.grad_norm_clip)
        soft_update(self.target_policy, self.policy, c.target_update_rate)
        soft_update(self.target_mixer, self.mixer, c.target_update_rate)
        return {"critic_loss": critic_loss, "q_mean": float(q_blocks.detach().mean())}

    @torch.no_grad()
    def targets(self, batch: EpisodeBatch, steps: Steps, inputs: Tensor, q_online: Tensor) -> Tensor:
        """Per-block TD(lambda) targets ``[B, T, K]`` with double-Q bootstrap values."""
        greedy = steps.rows(q_online, steps.reached).argmax(-1, keepdim=True)  # [R, N, 1]
        q_target = steps.rows(self.target_policy.unroll(inputs, batch.input_lengths), steps.reached)
        q_next = q_target.gather(-1, greedy).squeeze(-1)  # [R, N]
        values = steps.padded(
            self.target_mixer(q_next, steps.rows(batch.state, steps.reached))
        )  # [B, T+1, K]
        rewards = block_rewards(batch.rewards, self.member)  # [B, T, K]
        c = self.config
        return td_lambda_targets(rewards, batch.terminated, batch.mask, values, c.gamma, c.td_lambda)

    def modules(self) -> dict[str, torch.nn.Module]:
        return {"policy": self.policy, "mixer": self.mixer,
                "target_policy": self.target_policy, "target_mixer": self.target_mixer}  # fmt: skip

    def optimisers(self) -> dict[str, torch.optim.Optimizer]:
        return {"optimiser": self.optimiser}
