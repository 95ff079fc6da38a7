"""What the learners share: the task they are built for, their common settings, agent
inputs, block rewards and TD targets, the per-block TD loss, and the networks-with-targets
wiring of a gradient step plus a soft target update (paper Algorithm 1)."""

from __future__ import annotations

import copy
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from groundwork.errors import TrainingDiverged
from locfacmac.buffer import EpisodeBatch, flat_rows
from locfacmac.learners.inputs import InputSpec
from locfacmac.mixer import BlockMixers
from locfacmac.td import td_lambda_targets


@dataclass(frozen=True)
class TaskSpec:
    """The sizes of the task and the partition a learner is trained over."""

    n_agents: int
    n_actions: int
    obs_dim: int
    state_dim: int
    blocks: tuple[tuple[int, ...], ...]
    neighbourhoods: tuple[tuple[int, ...], ...]  # N_kappa(J), one per block
    episode_limit: int = 0  # steps per episode at most (the time inputs' range)
    # continuous actions: ``action_dim`` numbers per agent in [-action_bound, action_bound]
    # (``n_actions`` is 0); 0 for discrete actions
    action_dim: int = 0
    action_bound: float = 1.0

    @property
    def continuous(self) -> bool:
        return self.action_dim > 0

    @property
    def action_width(self) -> int:
        """Numbers per agent that stand for an action: one-hot width or ``action_dim``."""
        return self.action_dim if self.continuous else self.n_actions

    def inputs(self, agent_id: bool, time: str) -> InputSpec:
        """What the per-agent networks read (``locfacmac.learners.inputs``)."""
        bound = self.action_bound if self.continuous else 0.0
        return InputSpec(
            self.obs_dim, self.n_agents, self.action_width, self.episode_limit, agent_id, time, bound
        )


@dataclass(frozen=True)
class LearnerConfig:
    """The settings every learner reads, taken by name from the run's ``TrainConfig``
    (``groundwork.configs.config_from_fields``); ``mixer`` comes from the algorithm."""

    mixer: str  # a locfacmac.mixer kind: "qmix" (monotonic hypernetwork mixer), "nonmonotonic", "within_blocks" or "sum"
    gamma: float
    td_lambda: float
    target_update_rate: float
    critic_lr: float  # the value learner's agent nets and mixers; the actor-critic's critics and mixers
    optimiser: str
    grad_norm_clip: float
    hidden: int
    mixing_embed: int
    hypernet_embed: int
    share_params: bool
    agent_id: bool
    time_input: str  # time features in the agents', critics' and mixers' inputs (locfacmac.learners.inputs)
    optimistic_weight: float  # the TD loss's weight where the target is below the estimate (1: plain)
    device: str  # where the networks live; they are initialised on the CPU first, so a seed gives the same weights anywhere
    agent_net: str  # "gru" (the paper's recurrent agents) or "mlp" (feed-forward)
    # what the block mixers' hypernetworks read: "state" (the paper's global state) or
    # "neighbourhood" (the observations of N_kappa(J); locfacmac.mixer)
    mixer_reads: str


def block_mixers(task: TaskSpec, inputs: InputSpec, config: LearnerConfig) -> BlockMixers:
    """The learner's block mixers over ``task``'s neighbourhoods, reading what
    ``config.mixer_reads`` names (with the time features, as the agents do)."""
    width = task.obs_dim if config.mixer_reads == "neighbourhood" else task.state_dim
    return BlockMixers(
        task.neighbourhoods,
        task.n_agents,
        width + inputs.time_dim,
        config.mixer,
        config.mixing_embed,
        config.hypernet_embed,
        config.mixer_reads,
        task.blocks,
    )


def mixer_states(inputs: InputSpec, batch: EpisodeBatch, reads: str) -> Tensor:
    """What the mixers read over the batch's runs of steps: the global state ``[B, T+1, S
    (+ time)]``, or with ``reads`` "neighbourhood" every agent's observation ``[B, T+1, N,
    D (+ time)]``."""
    if reads == "neighbourhood":
        return inputs.observations(batch.obs, batch.start)
    return inputs.episode_states(batch.state, batch.start)


def membership(blocks: Sequence[Sequence[int]], n_agents: int) -> Tensor:
    """``M [N, K]`` with M[i, k] = 1 when agent i is in block k."""
    m = torch.zeros(n_agents, len(blocks), device="cpu")  # learners move it to their device
    for k, block in enumerate(blocks):
        m[list(block), k] = 1.0
    return m


def block_rewards(rewards: Tensor, member: Tensor) -> Tensor:
    """``r_J = sum_{j in J} r_j``: ``rewards [..., N]`` (local) -> ``[..., K]``."""
    return rewards @ member


@dataclass(frozen=True)
class Steps:
    """Where a padded batch of ``B`` episodes has real steps, as flat row indices.

    The feed-forward parts (critics, mixers, losses) run on these rows only, so their
    cost follows the steps that exist rather than ``B * T``.
    """

    B: int
    T: int
    taken: Tensor  # [V] rows of a [B, T+1] layout with t < length: steps with an action
    reached: Tensor  # [V + B] rows of a [B, T+1] layout with t <= length: observations
    taken_flat: Tensor  # [V] the same steps as rows of a [B, T] layout

    @classmethod
    def of(cls, mask: Tensor) -> Steps:
        B, T = mask.shape
        pad = mask.new_zeros(B, 1)
        taken = torch.cat([mask, pad], 1).flatten().nonzero().squeeze(1)
        reached = torch.cat([mask.new_ones(B, 1), mask], 1).flatten().nonzero().squeeze(1)
        return cls(B, T, taken, reached, mask.flatten().nonzero().squeeze(1))

    rows = staticmethod(flat_rows)

    def padded(self, values: Tensor) -> Tensor:
        """``values`` at the ``reached`` rows -> ``[B, T+1, ...]``, zero elsewhere."""
        out = values.new_zeros(self.B * (self.T + 1), *values.shape[1:])
        return out.index_copy(0, self.reached, values).view(self.B, self.T + 1, *values.shape[1:])


def td_targets(
    batch: EpisodeBatch, values: Tensor, member: Tensor, config: LearnerConfig, time_limit: int = 0
) -> Tensor:
    """Per-block TD(lambda) targets ``[B, T, K]`` from the block rewards ``r_J`` and the target
    networks' ``values [B, T+1, K]`` (see ``locfacmac.td``).

    With ``time_limit`` (the episode limit, where the nets read the time), the step that
    reaches it is terminal: the time is part of the state, so the episode's end is the
    MDP's (Pardo et al. 2018), and the state at the limit, which no loss ever trains,
    is never bootstrapped from."""
    rewards = block_rewards(batch.rewards, member)  # [B, T, K]
    terminated = batch.terminated
    if time_limit:
        T = batch.mask.shape[1]
        t = torch.arange(T, device=batch.mask.device)[None]
        t = t if batch.start is None else batch.start[:, None] + t  # [B|1, T]
        terminated = torch.maximum(terminated, (t + 1 >= time_limit).to(terminated.dtype) * batch.mask)
    return td_lambda_targets(rewards, terminated, batch.mask, values, config.gamma, config.td_lambda)


def block_td_loss(
    q: Tensor, targets: Tensor, optimistic_weight: float = 1.0, weights: Tensor | None = None
) -> Tensor:
    """``E_D[sum_J w_J (y_J - Q_J)^2]`` over the learned steps: ``q``, ``targets [V, K]``.

    ``optimistic_weight`` below 1 is Weighted QMIX's optimistic weighting (OW; Rashid et
    al. 2020), per block and step: w_J = 1 where the target is above the estimate, the
    given weight elsewhere, so Q_J leans towards the better returns its joint actions
    have had rather than their average under the others' exploration.  ``weights [V]``
    (0/1: pieces of episodes, the steps after the burn-in) restrict the mean."""
    error = targets.detach() - q
    if optimistic_weight == 1.0:
        per_step = (error**2).sum(-1)
    else:
        per_step = (torch.where(error.detach() > 0, 1.0, optimistic_weight) * error**2).sum(-1)
    return weighted_mean(per_step, weights)


def weighted_mean(x: Tensor, weights: Tensor | None) -> Tensor:
    return x.mean() if weights is None else (x * weights).sum() / weights.sum().clamp_min(1.0)


def loss_weights(batch: EpisodeBatch, steps: Steps) -> Tensor | None:
    """``[V]`` 0/1 weights of the taken rows where the batch has a ``loss_mask`` (pieces of
    episodes with a burn-in), else None (every real step counts)."""
    if batch.loss_mask is None:
        return None
    return batch.loss_mask.flatten().index_select(0, steps.taken_flat)


def make_optimiser(params: Iterable[nn.Parameter], kind: str, lr: float) -> torch.optim.Optimizer:
    params = list(params)
    if kind == "rmsprop":  # PyMARL's QMIX setting
        return torch.optim.RMSprop(params, lr=lr, alpha=0.99, eps=1e-5)
    return torch.optim.Adam(params, lr=lr)


def optimiser_steps(optimiser: torch.optim.Optimizer) -> int:
    """Steps ``optimiser`` has taken, by its own count (Adam's and RMSprop's ``step``)."""
    counts = [int(state["step"]) for state in optimiser.state.values() if "step" in state]
    return max(counts, default=0)


def apply_gradients(
    loss: Tensor, name: str, optimiser: torch.optim.Optimizer, params: Sequence[nn.Parameter], clip: float
) -> float:
    """Backpropagate ``loss`` into ``params`` only and step; a non-finite loss is not applied."""
    value = float(loss.detach())
    if not math.isfinite(value):
        raise TrainingDiverged(f"{name} is {value}")
    grads = torch.autograd.grad(loss, params, allow_unused=True)
    for p, g in zip(params, grads):
        p.grad = g
    norm = float(nn.utils.clip_grad_norm_(params, clip))
    if not math.isfinite(norm):
        raise TrainingDiverged(f"the gradient of {name} is {norm}")
    optimiser.step()
    return value


@torch.no_grad()
def soft_update(target: nn.Module, online: nn.Module, rate: float) -> None:
    """``theta' <- theta' + rate * (theta - theta')`` (the table's soft update, rate 0.5)."""
    for t, o in zip(target.parameters(), online.parameters()):
        t.lerp_(o, rate)


class TrainedNets:
    """Online networks trained by one optimiser, each with a frozen target copy that follows
    it by a soft update: the wiring every learner is made of.

    ``modules()`` names the nets and ``target_<name>`` their copies; the optimiser is
    ``optimiser_name`` in ``optimisers()`` (the names a checkpoint is saved under)."""

    def __init__(
        self,
        nets: dict[str, nn.Module],
        *,
        optimiser_name: str,
        kind: str,
        lr: float,
        clip: float,
        target_rate: float,
    ) -> None:
        self.nets = nets
        self.targets = {name: copy.deepcopy(net).requires_grad_(False) for name, net in nets.items()}
        self.params = [p for net in nets.values() for p in net.parameters()]
        self.optimiser = make_optimiser(self.params, kind, lr)
        self.optimiser_name, self.clip, self.target_rate = optimiser_name, clip, target_rate

    def step(self, loss: Tensor, what: str) -> float:
        """One gradient step of ``loss`` on these nets only; its value (see :func:`apply_gradients`)."""
        self.optimiser.zero_grad(set_to_none=True)
        return apply_gradients(loss, what, self.optimiser, self.params, self.clip)

    def follow(self) -> None:
        """Soft-update every target copy towards its online net."""
        for name, net in self.nets.items():
            soft_update(self.targets[name], net, self.target_rate)

    def modules(self) -> dict[str, nn.Module]:
        return {**self.nets, **{f"target_{name}": target for name, target in self.targets.items()}}

    def optimisers(self) -> dict[str, torch.optim.Optimizer]:
        return {self.optimiser_name: self.optimiser}


def gumbel_noise(shape: torch.Size, generator: torch.Generator, device: torch.device) -> Tensor:
    """Standard Gumbel draws ``-log(-log u)``: ``argmax(logits + noise)`` is a draw of
    ``softmax(logits)`` (drawn on the generator's device: one stream, whatever the device)."""
    u = torch.rand(shape, generator=generator, device=generator.device).to(device)
    return -torch.log(-torch.log(u.clamp_(1e-10, 1 - 1e-7)))


def straight_through_gumbel(logits: Tensor, temperature: float, generator: torch.Generator) -> Tensor:
    """A one-hot sample of softmax(logits) whose gradient is that of the relaxed sample
    (straight-through Gumbel-softmax, as FACMAC's discrete actors): ``[..., A]``."""
    soft = torch.softmax((logits + gumbel_noise(logits.shape, generator, logits.device)) / temperature, -1)
    hard = F.one_hot(soft.argmax(-1), logits.shape[-1]).to(soft.dtype)
    return hard - soft.detach() + soft
