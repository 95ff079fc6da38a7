"""The on-policy learner: IPPO, MAPPO and Loc-PPO, PPO over the blocks of a partition.

Per-agent stochastic policies pi_i(a | tau_i) (the same per-agent nets as the other
learners, feed-forward in the recipe) and one value net per block J of the partition.
V_J reads the observations of N_kappa(J), the agents within kappa hops of J, and learns
the discounted sum of block J's local rewards; agent i's advantage is GAE(lambda) of its
block's value.  This is the truncated, kappa-hop value function of networked MARL (Qu,
Wierman and Li 2020) in PPO form, over the same partition and kappa as Loc-FACMAC:

* IPPO: singleton blocks, kappa 0: each agent's value reads its own observation and
  learns its own reward;
* MAPPO: one block whose value reads the global state (the algorithm's ``mixer`` is
  ``state``) and learns the global reward;
* Loc-PPO: any partition and kappa.

One update is PPO's: the rollout the training loop has just collected (``num_envs``
whole episodes), its log-probabilities and values under the nets that collected it,
then ``ppo_epochs`` passes over ``ppo_minibatches`` random minibatches of its steps, each
a gradient step of the clipped surrogate with an entropy bonus (the actors) and one of
the clipped value loss (the values, on returns scaled by their running spread),
advantages normalised over the rollout.

Discrete actions are categorical over the net's logits.  Continuous ones are Gaussian
around ``bound * tanh(out)`` with a learned, state-independent log standard deviation
per agent and action component; the sample itself is stored (the env clips it), so its
log-probability is exact.  Greedy tests act by the mode (``locfacmac.acting``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import torch
from torch import Tensor, nn

from locfacmac.action_noise import gaussian_noise
from locfacmac.buffer import EpisodeBatch
from locfacmac.learners.common import (
    LearnerConfig,
    Steps,
    TaskSpec,
    apply_gradients,
    gumbel_noise,
    make_optimiser,
    membership,
    td_targets,
)
from locfacmac.mixer import gather_block_features, neighbourhood_index
from locfacmac.networks import agent_rows, make_agents

VALUE_INPUTS = ("neighbourhood", "state")  # what a block's value reads: the algorithm's mixer


@dataclass(frozen=True)
class OnPolicyConfig(LearnerConfig):
    actor_lr: float
    critic_hidden: int
    ppo_epochs: int
    ppo_minibatches: int
    ppo_clip: float  # the surrogate's clip on the probability ratio
    value_clip: float  # the value loss's clip on the change from the rollout's values; 0: none
    entropy_coef: float
    gae_lambda: float
    log_std_init: float  # continuous actions: the initial log std, as a share of the bound


class BlockValues(nn.Module):
    """V_J for every block J in one batched call: ``[R, N, D]`` observations (and
    ``[R, S]`` states) -> ``[R, K]``.

    Each block reads its neighbourhood's observations side by side, padded with zeros to
    the widest neighbourhood (the padding's weights never see a nonzero input), or, with
    ``reads="state"``, the global state.  Each block owns its weights."""

    def __init__(
        self,
        neighbourhoods: tuple[tuple[int, ...], ...],
        n_agents: int,
        obs_dim: int,
        state_dim: int,
        reads: str,
        hidden: int,
    ) -> None:
        super().__init__()
        K = len(neighbourhoods)
        self.reads = reads
        index = neighbourhood_index(neighbourhoods, n_agents)
        self.register_buffer("index", index, persistent=False)
        width = state_dim if reads == "state" else index.shape[1] * obs_dim
        self.net = make_agents("mlp", K, width, 1, hidden, share=False)

    def forward(self, obs: Tensor, state: Tensor) -> Tensor:
        K = self.index.shape[0]
        if self.reads == "state":
            x = state[:, None].expand(-1, K, -1)
        else:
            x = gather_block_features(obs, self.index).transpose(0, 1)  # [R, K, widest * D]
        return self.net.rows(x).squeeze(-1)


class ReturnScale(nn.Module):
    """Each block's running mean and variance of its returns over every rollout so far
    (Chan et al.'s parallel update): the values learn ``(G - mean) / std`` and are read back
    through it, so one learning rate and one value clip fit returns of any size (MAPPO's
    value normalisation, Yu et al. 2022)."""

    def __init__(self, blocks: int) -> None:
        super().__init__()
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.register_buffer("mean", torch.zeros(blocks, dtype=torch.float64))
        self.register_buffer("m2", torch.zeros(blocks, dtype=torch.float64))

    def std(self) -> Tensor:
        if self.count < 2:
            return torch.ones_like(self.mean)
        return (self.m2 / self.count).sqrt().clamp_min(1e-4)

    def add(self, returns: Tensor) -> None:
        """Fold in a rollout's returns ``[V, K]``."""
        x = returns.double()
        n, mean = x.shape[0], x.mean(0)
        delta = mean - self.mean
        total = self.count + n
        self.m2 += ((x - mean) ** 2).sum(0) + delta**2 * self.count * n / total
        self.mean += delta * n / total
        self.count.fill_(total)

    def normalised(self, returns: Tensor) -> Tensor:
        return ((returns - self.mean) / self.std()).to(returns.dtype)

    def returns(self, normalised: Tensor) -> Tensor:
        return (normalised * self.std() + self.mean).to(normalised.dtype)


class LogStd(nn.Module):
    """The Gaussian policies' log standard deviations ``[N, D]``: one per agent and action
    component, shared by every state (a module, so checkpoints hold it like any net)."""

    def __init__(self, n_agents: int, action_dim: int, initial: float) -> None:
        super().__init__()
        self.value = nn.Parameter(torch.full((n_agents, action_dim), initial, device="cpu"))


class OnPolicyLearner:
    """Stochastic per-agent policies and per-block values, trained by PPO on fresh rollouts."""

    on_policy = True  # the training loop gives it each rollout once, and keeps no replay

    def __init__(self, task: TaskSpec, config: OnPolicyConfig) -> None:
        if config.mixer not in VALUE_INPUTS:
            raise ValueError(
                f"the on-policy learner's values read {' or '.join(VALUE_INPUTS)}, got {config.mixer!r}"
            )
        self.task, self.config = task, config
        N = task.n_agents
        self.inputs = task.inputs(config.agent_id, config.time_input)
        self.time_limit = task.episode_limit if self.inputs.time_dim else 0  # see td_targets
        self.policy = make_agents(
            config.agent_net,
            N,
            self.inputs.dim,
            task.action_width,
            config.hidden,
            config.share_params,
            self.inputs.id_at,
        )
        time = self.inputs.time_dim
        self.values = BlockValues(
            task.neighbourhoods,
            N,
            task.obs_dim + time,
            task.state_dim + time,
            config.mixer,
            config.critic_hidden,
        )
        self.log_std = LogStd(N, max(task.action_dim, 1), config.log_std_init)  # read where continuous
        self.scale = ReturnScale(len(task.blocks))
        for net in (self.policy, self.values, self.log_std, self.scale):
            net.to(config.device)
        self.actor_params = [
            *self.policy.parameters(),
            *(self.log_std.parameters() if task.continuous else []),
        ]
        self.value_params = list(self.values.parameters())
        self.actor_optimiser = make_optimiser(self.actor_params, config.optimiser, config.actor_lr)
        self.value_optimiser = make_optimiser(self.value_params, config.optimiser, config.critic_lr)
        self.member = membership(task.blocks, N).to(config.device)  # [N, K]
        self.gradient_steps = config.ppo_epochs * config.ppo_minibatches  # per update

    # -- the policy -------------------------------------------------------------------

    def distribution(self, out: Tensor) -> torch.distributions.Distribution:
        """pi(. | tau) from the policy net's outputs ``[..., N, A]``; one event per agent."""
        if not self.task.continuous:
            return torch.distributions.Categorical(logits=out)
        bound = self.task.action_bound
        std = self.log_std.value.exp() * bound  # [N, D]
        normal = torch.distributions.Normal(torch.tanh(out) * bound, std.expand_as(out))
        return torch.distributions.Independent(normal, 1)

    @torch.no_grad()
    def sample(self, out: Tensor, generator: torch.Generator) -> Tensor:
        """Actions drawn from pi while collecting: ``[B, N]`` (int64) or ``[B, N, D]``."""
        if not self.task.continuous:
            return (out + gumbel_noise(out.shape, generator, out.device)).argmax(-1)
        bound = self.task.action_bound
        noise = gaussian_noise(out.shape, 1.0, None, generator, out.device)
        return torch.tanh(out) * bound + noise * (self.log_std.value.exp() * bound)

    # -- one update -------------------------------------------------------------------

    def update(self, batch: EpisodeBatch, generator: torch.Generator) -> dict[str, float]:
        c = self.config
        steps = Steps.of(batch.mask)
        inputs = self.inputs.episodes(batch.obs, batch.actions)  # [B, T+1, N, in]
        obs = self.inputs.observations(batch.obs)  # [B, T+1, N, D (+ time)]
        state = self.inputs.episode_states(batch.state)  # [B, T+1, S (+ time)]
        actions = steps.rows(batch.actions, steps.taken_flat)  # [V, N] or [V, N, D]
        with torch.no_grad():
            scaled = self.values(steps.rows(obs, steps.reached), steps.rows(state, steps.reached))
            values = steps.padded(self.scale.returns(scaled))  # [B, T+1, K]
            # GAE(lambda) advantages are the lambda-returns less the values they were built from
            returns = td_targets(
                batch, values, self.member, replace(c, td_lambda=c.gae_lambda), self.time_limit
            )
            returns = steps.rows(returns, steps.taken_flat)  # [V, K]
            old_values = steps.rows(values, steps.taken)  # [V, K]
            advantages = (returns - old_values) @ self.member.T  # [V, N]: each agent its block's
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
            old_log_prob = self.log_prob(inputs, batch, steps, steps.taken, actions)
            self.scale.add(returns)
            targets, old_scaled = self.scale.normalised(returns), self.scale.normalised(old_values)
        V = len(steps.taken)
        size = math.ceil(V / c.ppo_minibatches)
        sums, n = {"critic_loss": 0.0, "actor_loss": 0.0}, 0
        for _ in range(c.ppo_epochs):
            order = torch.randperm(V, generator=generator, device=generator.device).to(actions.device)
            for rows in order.split(size):
                n += 1
                taken = steps.taken.index_select(0, rows)
                log_prob, entropy = self.log_prob(inputs, batch, steps, taken, actions[rows], entropy=True)
                ratio = (log_prob - old_log_prob[rows]).exp()
                adv = advantages[rows]
                surrogate = torch.minimum(ratio * adv, ratio.clamp(1 - c.ppo_clip, 1 + c.ppo_clip) * adv)
                actor_loss = -surrogate.mean() - c.entropy_coef * entropy.mean()
                sums["actor_loss"] += self.step(
                    actor_loss, "the actor loss", self.actor_optimiser, self.actor_params
                )
                v = self.values(steps.rows(obs, taken), steps.rows(state, taken))
                error = (v - targets[rows]) ** 2
                if c.value_clip > 0:
                    old = old_scaled[rows]
                    clipped = old + (v - old).clamp(-c.value_clip, c.value_clip)
                    error = torch.maximum(error, (clipped - targets[rows]) ** 2)
                value_loss = error.sum(-1).mean()
                sums["critic_loss"] += self.step(
                    value_loss, "the value loss", self.value_optimiser, self.value_params
                )
        return {**{k: v / n for k, v in sums.items()}, "q_mean": float(old_values.mean())}

    def log_prob(
        self,
        inputs: Tensor,
        batch: EpisodeBatch,
        steps: Steps,
        rows: Tensor,
        actions: Tensor,
        entropy: bool = False,
    ) -> Tensor | tuple[Tensor, Tensor]:
        """log pi_i(a_i | tau_i) ``[R, N]`` of ``actions`` at flat ``rows`` of the ``[B, T+1]``
        layout (and each agent's entropy there)."""
        pi = self.distribution(agent_rows(self.policy, inputs, batch.input_lengths, rows))
        return (pi.log_prob(actions), pi.entropy()) if entropy else pi.log_prob(actions)

    def step(
        self, loss: Tensor, what: str, optimiser: torch.optim.Optimizer, params: list[nn.Parameter]
    ) -> float:
        optimiser.zero_grad(set_to_none=True)
        return apply_gradients(loss, what, optimiser, params, self.config.grad_norm_clip)

    def modules(self) -> dict[str, nn.Module]:
        return {
            "policy": self.policy,
            "values": self.values,
            "log_std": self.log_std,
            "return_scale": self.scale,
        }

    def optimisers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor_optimiser": self.actor_optimiser, "value_optimiser": self.value_optimiser}
