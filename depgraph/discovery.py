"""One discovery run: independent Q-learners fill a buffer while the pair critics learn xi.

``discover(config)`` returns the raw xi matrix (paper Section IV-B, Algorithm 2).  In
``batched`` mode every pair critic trains from the same replay batches in one grouped
network, so discovery costs about one training run.  ``sequential`` mode is Algorithm 2
as written: for each ordered pair, a fresh data-collecting run with its own independent
learners and that one pair's critic, for the same number of env steps (and so the same
number of updates per pair); it is kept for comparison.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torch import Tensor

from depgraph.pair_critics import PairCritics, influence, ordered_pairs, pair_td_loss
from locfacmac.acting import AgentActor, epsilon_at
from locfacmac.buffer import EpisodeBatch, collect_episodes
from locfacmac.configs import config_from_overrides, is_real, positive_float, positive_int
from locfacmac.envs import make_env
from locfacmac.errors import InvalidInput
from locfacmac.learners.common import Steps, agent_inputs, apply_gradients, make_optimiser, soft_update
from locfacmac.progress import progress_bar
from locfacmac.train_config import resolve_train_config
from locfacmac.training import Run, build_run

MODES = ("batched", "sequential")


@dataclass(frozen=True)
class DiscoverConfig:
    env: str = "multi_cartpole"
    env_args: dict[str, Any] = field(default_factory=dict)
    steps: int = 40_000  # env steps of data collection (per pair in sequential mode)
    seed: int = 0
    num_envs: int = 8
    mode: str = "batched"
    threshold: str = "otsu"
    symmetrise: str = "max"
    batch_size: int = 32
    lr: float = 0.0005
    gamma: float = 0.99  # the learners' discount; on multi-cart-pole 0.9 gave xi a clearer line (notes)
    hidden: int = 64
    epsilon_anneal_steps: int | None = None  # None: half of ``steps``
    buffer_episodes: int = 2000
    updates_per_iteration: int = 4  # learner and pair-critic updates per collected batch of episodes
    xi_batches: int = 8  # replay batches averaged into xi at the end
    threads: int = 1

    def validate(self) -> None:
        for key in (
            "steps",
            "num_envs",
            "batch_size",
            "hidden",
            "buffer_episodes",
            "xi_batches",
            "threads",
            "updates_per_iteration",
        ):
            positive_int("discover", key, getattr(self, key))
        positive_float("discover", "lr", self.lr)
        if not is_real(self.gamma) or not 0 <= self.gamma <= 1:
            raise InvalidInput(f"discover: gamma must be a number in [0, 1], got {self.gamma!r}")
        if self.mode not in MODES:
            raise InvalidInput(f"discover: mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if self.epsilon_anneal_steps is not None:
            positive_int("discover", "epsilon_anneal_steps", self.epsilon_anneal_steps)


def discover_config(overrides: dict[str, Any]) -> DiscoverConfig:
    return config_from_overrides(DiscoverConfig, overrides, "discover")


def learner_run(config: DiscoverConfig, seed: int) -> Run:
    """Independent Q-learners (the value learner over singleton blocks, kappa 0)."""
    train_config = resolve_train_config({
        "env": config.env, "env_args": config.env_args, "alg": "iql", "seed": seed, "num_envs": config.num_envs,
        "batch_size": config.batch_size, "critic_lr": config.lr, "buffer_episodes": config.buffer_episodes,
        "epsilon_anneal_steps": config.epsilon_anneal_steps or max(config.steps // 2, 1),
        "threads": config.threads, "test_episodes": 1, "gamma": config.gamma,
    })  # fmt: skip
    return build_run(train_config)


@torch.no_grad()
def pair_targets(run: Run, target: PairCritics, batch: EpisodeBatch, steps: Steps, inputs: Tensor) -> Tensor:
    """``y [P, V]``: agent i's local reward plus the discounted target q_i^j at the next
    step, where both agents take their independent learner's greedy action."""
    greedy = run.learner.policy.unroll(inputs, batch.input_lengths).argmax(-1)  # [B, T+1, N]
    after = steps.taken + 1  # the step after each taken one, same episode
    g = Steps.rows(greedy, after)  # [V, N]
    q_next = target(Steps.rows(inputs, after))  # [P, V, A, A]
    A = q_next.shape[-1]
    pairs = target.pairs
    index = g.index_select(1, pairs[:, 0]).t() * A + g.index_select(1, pairs[:, 1]).t()  # [P, V]
    nxt = q_next.reshape(*q_next.shape[:2], A * A).gather(-1, index[..., None]).squeeze(-1)  # [P, V]
    rewards = Steps.rows(batch.rewards, steps.taken_flat).index_select(1, pairs[:, 0]).t()  # [P, V]
    keep = 1 - Steps.rows(batch.terminated, steps.taken_flat)[None, :]
    return rewards + run.config.gamma * keep * nxt


def train_pairs(config: DiscoverConfig, pairs: Tensor, seed: int, bar: Any = None) -> Tensor:
    """Collect ``config.steps`` env steps while training the learners and the critics of
    ``pairs``; returns their mean influence ``[P]`` over ``xi_batches`` replay batches."""
    run = learner_run(config, seed)
    c = run.config
    critics = PairCritics(pairs, run.task.input_dim(False), run.task.n_actions, config.hidden)
    target = copy.deepcopy(critics).requires_grad_(False)
    params = list(critics.parameters())
    optimiser = make_optimiser(params, "adam", config.lr)
    actor = AgentActor(run.learner.policy, run.task.n_actions, False)
    t_env = 0
    while t_env < config.steps:
        epsilon = epsilon_at(t_env, c.epsilon_start, c.epsilon_finish, c.epsilon_anneal_steps)
        actor.reset(c.num_envs)
        episodes = collect_episodes(run.env, lambda obs, s, t, e=epsilon: actor(obs, e, run.generator))
        run.buffer.insert(episodes)
        done = int(episodes.mask.sum())
        t_env += done
        if bar is not None:
            bar.update(done)
        if len(run.buffer) < c.batch_size:
            continue
        for _ in range(config.updates_per_iteration):
            batch = run.buffer.sample(c.batch_size, run.generator)
            run.learner.update(batch, run.generator)
            steps = Steps.of(batch.mask)
            inputs = agent_inputs(batch.obs, batch.actions, run.task.n_actions, False)
            rows = Steps.rows(inputs, steps.taken)  # [V, N, in]
            actions = Steps.rows(batch.actions, steps.taken_flat)  # [V, N]
            targets = pair_targets(run, target, batch, steps, inputs)
            loss = pair_td_loss(critics(rows), critics.pairs, actions, targets)
            optimiser.zero_grad(set_to_none=True)
            apply_gradients(loss, "the pair critic loss", optimiser, params, c.grad_norm_clip)
            soft_update(target, critics, c.target_update_rate)
    return mean_influence(run, critics, config.xi_batches)


@torch.no_grad()
def mean_influence(run: Run, critics: PairCritics, batches: int) -> Tensor:
    total, count = torch.zeros(critics.pairs.shape[0], dtype=torch.float64), 0
    for _ in range(batches):
        batch = run.buffer.sample(run.config.batch_size, run.generator)
        steps = Steps.of(batch.mask)
        rows = Steps.rows(agent_inputs(batch.obs, batch.actions, run.task.n_actions, False), steps.taken)
        total += influence(critics(rows)).double().sum(1)
        count += rows.shape[0]
    return total / max(count, 1)


@dataclass(frozen=True)
class Discovery:
    xi: np.ndarray  # [N, N], zero diagonal
    wall_s: float
    env_steps: int


def discover(config: DiscoverConfig, show_progress: bool = True) -> Discovery:
    """The xi matrix of ``config.env``: xi[i, j] is agent j's influence on agent i's value."""
    torch.set_num_threads(config.threads)
    n = make_env(config.env, **config.env_args).n_agents
    pairs = ordered_pairs(n)
    start = time.perf_counter()
    per_pair_runs = 1 if config.mode == "batched" else len(pairs)
    total = config.steps * per_pair_runs
    with progress_bar(total, f"discover {config.env} ({config.mode})", show_progress, unit="step") as bar:
        if config.mode == "batched":
            values = train_pairs(config, pairs, config.seed, bar)
        else:
            values = torch.cat(
                [train_pairs(config, pairs[p : p + 1], config.seed, bar) for p in range(len(pairs))]
            )
    xi = np.zeros((n, n))
    xi[pairs[:, 0].numpy(), pairs[:, 1].numpy()] = values.numpy()
    return Discovery(xi, time.perf_counter() - start, total)
