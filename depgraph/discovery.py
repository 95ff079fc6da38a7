"""One discovery run: independent Q-learners fill a buffer while the pair critics learn xi.

``discover(config)`` returns the raw xi matrix (paper Section IV-B, Algorithm 2).  In
``batched`` mode every pair critic trains from the same replay batches in one grouped
network, so discovery costs about one training run.  ``sequential`` mode is Algorithm 2
as written: for each ordered pair, a fresh data-collecting run with its own independent
learners and that one pair's critic, for the same number of env steps (and so the same
number of updates per pair); it is kept for comparison.  ``rollout`` mode measures the
same xi on the simulator itself, by counterfactual rollouts, with no critics to learn
(``depgraph.rollouts``).

On continuous actions the pair critics take the action pair as inputs
(``depgraph.pair_critics.ContinuousPairCritics``) and xi's max and variance run over
``action_samples`` sampled actions per state; there is no greedy action to bootstrap
from, so they value uniformly random play on uniformly random data (``pair_policy``
"uniform", ``epsilon_finish`` 1, the defaults there).
"""

from __future__ import annotations

import copy
import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torch import Tensor

from depgraph.pair_critics import ContinuousPairCritics, PairCritics, ordered_pairs, pair_td_loss
from depgraph.rollouts import action_choices, rollout_steps, rollout_xi
from depgraph.significance import ALPHA, Evidence
from groundwork.configs import config_from_overrides, is_real, positive_float, positive_int
from groundwork.errors import InvalidInput
from groundwork.progress import progress_bar
from locfacmac.acting import AgentActor, epsilon_at, exploration_draws
from locfacmac.buffer import EpisodeBatch, EpisodeBuffer, collect_episodes
from locfacmac.envs import env_config, env_spec, has_continuous_actions, make_env
from locfacmac.learners import learner_kind
from locfacmac.learners.common import Steps, apply_gradients, make_optimiser, soft_update
from locfacmac.train_config import TrainConfig, check_device, resolve_train_config
from locfacmac.training import Run, build_run

MODES = ("batched", "sequential", "rollout")
# "row" puts every agent's influences on one scale: xi_ij / max_k xi_ik, the share of the
# strongest influence on agent i that j has.  Raw xi compares agents whose values move on
# very different scales (a hallway group that scores 20 times less often has its whole
# row 100 times smaller), so a global threshold or ranking sees only the loud rows.
NORMALISE = ("none", "row")
PAIR_POLICIES = ("greedy", "uniform")
LEARNER_EPSILON_FINISH = TrainConfig.__dataclass_fields__["epsilon_finish"].default
CONTINUOUS_DEFAULTS = {"pair_policy": "uniform", "epsilon_finish": 1.0}
# Sampled actions per state on continuous envs, by mode (BENCHMARKS.md, "Continuous
# actions"): rollouts cost little per sample (5: f1 1 on 5 of 5 seeds of 6 carts and of bcn,
# under 11 s); the critics evaluate every sample in their targets and every pair of
# samples in xi, and 2 found the 4-cart line as 5 did (within / across 4.2 against 4.3)
# in 0.44x the time.
ACTION_SAMPLES = {"rollout": 5, "batched": 2, "sequential": 2}


@dataclass(frozen=True, kw_only=True)
class DiscoverConfig:
    """Build it with :func:`discover_config`, which fills the fields without a default."""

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
    # the learners' and pair critics' discount.  0.99 rather than 0.9 on multi-cart-pole: a push
    # moves a neighbour's return over tens of steps, so a long horizon raises the neighbours'
    # xi relative to the own-action spread (by simulation, neighbour / own: 1/5-1/9 at 0.99,
    # 1/30-1/70 at 0.9)
    gamma: float = 0.99
    hidden: int = 64
    epsilon_anneal_steps: int  # default: half of ``steps``
    epsilon_finish: float  # default: the learners' 0.05; 1.0 keeps every action uniform
    buffer_episodes: int = 2000
    updates_per_iteration: int = 4  # learner and pair-critic updates per collected batch of episodes
    pair_updates: int = 1  # pair-critic updates (each on a fresh replay batch) per learner update
    pair_lr: float  # default: lr
    pair_target_rate: float  # the pair critics' soft target update; default: the learners' 0.01
    pair_policy: str = "greedy"  # next actions in the pair target: "greedy" (the learners') or "uniform"
    pair_last_action: bool = True  # the pair critics also see each agent's last action (False: observations)
    xi_batches: int = 8  # replay batches averaged into xi at each of the xi_checkpoints
    xi_checkpoints: int = 1  # xi is averaged over this many points evenly spread over the second half
    # share of the replay kept for episodes in which some agent was rewarded (0: a plain ring);
    # where rewards are rare, the few episodes that show them must outlive their turn
    reward_reserve: float = 0.0
    normalise: str = "none"  # "row": each row of xi divided by its largest entry (see NORMALISE)
    threads: int = 1
    device: str = "cpu"  # "cuda" where torch sees a GPU: envs, buffer, learners and critics live there
    # rollout mode (``steps``, the learners and the critics do not apply): sampled states,
    # worlds per value of an agent's first action, and steps rolled forward from each state
    rollout_states: int = 256
    rollout_repeats: int = 2  # at least 2: the noise floor compares two halves of them
    rollout_horizon: int = 20
    # the family-wise error rate at which an edge must clear its noise floor to be kept,
    # where the mode measures one (rollout); 1 keeps whatever the threshold keeps
    alpha: float = ALPHA
    # continuous actions: the values of a_i and of a_j sampled per state (uniform in the
    # bounds), in rollout mode and for the pair critics' xi and uniform targets alike.
    # Default 5 in rollout mode, 2 for the critics (ACTION_SAMPLES, measured)
    action_samples: int

    def validate(self) -> None:
        for key in (
            "steps",
            "num_envs",
            "batch_size",
            "hidden",
            "buffer_episodes",
            "xi_batches",
            "xi_checkpoints",
            "threads",
            "updates_per_iteration",
            "pair_updates",
            "rollout_states",
            "rollout_repeats",
            "rollout_horizon",
            "action_samples",
        ):
            positive_int("discover", key, getattr(self, key))
        if self.rollout_repeats < 2:
            raise InvalidInput(
                f"discover: rollout_repeats must be at least 2 (the noise floor compares two halves of the "
                f"worlds), got {self.rollout_repeats}"
            )
        if not is_real(self.alpha) or not 0 < self.alpha <= 1:
            raise InvalidInput(f"discover: alpha must be a number in (0, 1], got {self.alpha!r}")
        positive_float("discover", "lr", self.lr)
        positive_float("discover", "pair_lr", self.pair_lr)
        if not is_real(self.pair_target_rate) or not 0 < self.pair_target_rate <= 1:
            raise InvalidInput(f"discover: pair_target_rate must be in (0, 1], got {self.pair_target_rate!r}")
        if not is_real(self.gamma) or not 0 <= self.gamma <= 1:
            raise InvalidInput(f"discover: gamma must be a number in [0, 1], got {self.gamma!r}")
        if self.pair_policy not in PAIR_POLICIES:
            raise InvalidInput(
                f"discover: pair_policy must be one of {', '.join(PAIR_POLICIES)}, got {self.pair_policy!r}"
            )
        if not is_real(self.epsilon_finish) or not 0 <= self.epsilon_finish <= 1:
            raise InvalidInput(
                f"discover: epsilon_finish must be a number in [0, 1], got {self.epsilon_finish!r}"
            )
        if not is_real(self.reward_reserve) or not 0 <= self.reward_reserve < 1:
            raise InvalidInput(
                f"discover: reward_reserve must be a share in [0, 1), got {self.reward_reserve!r}"
            )
        if self.normalise not in NORMALISE:
            raise InvalidInput(
                f"discover: normalise must be one of {', '.join(NORMALISE)}, got {self.normalise!r}"
            )
        if self.mode not in MODES:
            raise InvalidInput(f"discover: mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        positive_int("discover", "epsilon_anneal_steps", self.epsilon_anneal_steps)
        check_device(self.device, "discover")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise InvalidInput(f"discover: seed must be an integer, got {self.seed!r}")
        if not isinstance(self.env_args, dict):
            raise InvalidInput(f"discover: env_args must be a mapping of env settings, got {self.env_args!r}")
        env_config(self.env, **self.env_args)


def discover_config(overrides: dict[str, Any]) -> DiscoverConfig:
    """The config of ``overrides`` over the env's ``discover_defaults`` (``locfacmac.envs.registry``)
    over the dataclass defaults, with the derived defaults filled in.  A None means "not
    given" (``--steps`` left out)."""
    given = {k: v for k, v in overrides.items() if v is not None}
    env = given.get("env", DiscoverConfig.env)
    env_defaults = env_spec(env).discover_defaults if isinstance(env, str) else {}
    env_args = given.get("env_args", {})
    if isinstance(env, str) and isinstance(env_args, dict) and has_continuous_actions(env, **env_args):
        env_defaults = {**env_defaults, **CONTINUOUS_DEFAULTS}  # the only play critics can value there
    config = {**env_defaults, **given}
    steps = config.get("steps", DiscoverConfig.steps)
    derived = {
        "epsilon_anneal_steps": max(steps // 2, 1) if isinstance(steps, int) else steps,
        "epsilon_finish": LEARNER_EPSILON_FINISH,
        "pair_lr": config.get("lr", DiscoverConfig.lr),
        "pair_target_rate": learner_kind("value").train_defaults["target_update_rate"],
        "action_samples": ACTION_SAMPLES.get(config.get("mode", DiscoverConfig.mode), 2),
    }
    return config_from_overrides(DiscoverConfig, {**derived, **config}, "discover")


def learner_run(config: DiscoverConfig, seed: int) -> Run:
    """Independent Q-learners (the value learner over singleton blocks, kappa 0).  On
    continuous actions there are none; play is uniform there and the learners are never
    trained, so the run holds FACMAC's (its buffer, inputs and env are what is used)."""
    train_config = resolve_train_config(
        {
            "env": config.env,
            "env_args": config.env_args,
            "alg": "facmac" if has_continuous_actions(config.env, **config.env_args) else "iql",
            # the learners discovery measured its settings with (DISCOVER_DEFAULTS): the tuned
            # profile's changes were chosen for returns, not for the xi estimates
            "profile": "paper",
            "seed": seed,
            "num_envs": config.num_envs,
            "batch_size": config.batch_size,
            "critic_lr": config.lr,
            "buffer_episodes": config.buffer_episodes,
            "epsilon_anneal_steps": config.epsilon_anneal_steps,
            "epsilon_finish": config.epsilon_finish,
            "threads": config.threads,
            "test_episodes": 1,
            "gamma": config.gamma,
            "device": config.device,
        }
    )
    run = build_run(train_config)
    if config.reward_reserve:
        env = run.env
        buffer = EpisodeBuffer(
            config.buffer_episodes,
            env.episode_limit,
            env.n_agents,
            env.obs_dim,
            env.state_dim,
            reserve=int(config.reward_reserve * config.buffer_episodes),
            device=config.device,
        )
        run = dataclasses.replace(run, buffer=buffer)
    return run


def pair_inputs(batch: EpisodeBatch, inputs: Tensor, last_action: bool) -> Tensor:
    """The pair critics' per-agent inputs ``[B, T+1, N, in]``: the learners' ``inputs`` or the bare observations."""
    return inputs if last_action else batch.obs


@torch.no_grad()
def pair_targets(
    run: Run,
    target: PairCritics,
    batch: EpisodeBatch,
    steps: Steps,
    inputs: Tensor,
    policy: str = "greedy",
    last_action: bool = True,
) -> Tensor:
    """``y [P, V]``: agent i's local reward plus the discounted target q_i^j at the next
    step, where i and j take their independent learners' greedy actions (``policy``
    "greedy") or the mean over all their action pairs ("uniform": the value of uniformly
    random play, expected SARSA; on uniform data it is on-policy and needs no learner)."""
    after = steps.taken + 1  # the step after each taken one, same episode
    seen_next = Steps.rows(pair_inputs(batch, inputs, last_action), after)
    pairs = target.pairs
    if policy == "uniform":
        nxt = target.uniform_value(seen_next, run.generator)  # [P, V]
    else:
        q_next = target(seen_next)  # [P, V, A, A]
        greedy = run.learner.policy.unroll(inputs, batch.input_lengths).argmax(-1)  # [B, T+1, N]
        g = Steps.rows(greedy, after)  # [V, N]
        A = q_next.shape[-1]
        index = g.index_select(1, pairs[:, 0]).t() * A + g.index_select(1, pairs[:, 1]).t()  # [P, V]
        nxt = q_next.reshape(*q_next.shape[:2], A * A).gather(-1, index[..., None]).squeeze(-1)  # [P, V]
    rewards = Steps.rows(batch.rewards, steps.taken_flat).index_select(1, pairs[:, 0]).t()  # [P, V]
    keep = 1 - Steps.rows(batch.terminated, steps.taken_flat)[None, :]
    return rewards + run.config.gamma * keep * nxt


def pair_critics(run: Run, pairs: Tensor, in_dim: int, config: DiscoverConfig) -> torch.nn.Module:
    """The critics of ``pairs`` for ``run``'s env: tables over discrete action pairs, or
    the continuous ones (``action_samples`` draws per state)."""
    env = run.env
    if env.continuous:
        return ContinuousPairCritics(
            pairs, in_dim, env.action_dim, env.action_bound, config.action_samples, config.hidden
        )
    return PairCritics(pairs, in_dim, env.n_actions, config.hidden)


def train_pairs(config: DiscoverConfig, pairs: Tensor, seed: int, bar: Any = None) -> tuple[Tensor, int]:
    """Collect ``config.steps`` env steps while training the learners and the critics of
    ``pairs``; returns their mean influence ``[P]`` over ``xi_batches`` replay batches,
    averaged over ``xi_checkpoints`` points of the second half of training (the critics'
    a_j spread jitters from update to update; the average steadies it)."""
    run = learner_run(config, seed)
    c = run.config
    in_dim = run.learner.inputs.dim if config.pair_last_action else run.env.obs_dim
    critics = pair_critics(run, pairs, in_dim, config).to(config.device)
    target = copy.deepcopy(critics).requires_grad_(False)
    params = list(critics.parameters())
    optimiser = make_optimiser(params, "adam", config.pair_lr)
    rate = config.pair_target_rate
    actor = AgentActor(run.learner.policy, run.learner.inputs)
    A = run.task.n_actions
    # the learners act only through epsilon-greedy play and greedy pair targets: with neither,
    # training them would change nothing but the time taken
    learners_matter = config.pair_policy == "greedy" or min(c.epsilon_start, c.epsilon_finish) < 1
    t_env, checks, total = 0, 0, 0
    # measure xi at evenly spaced points of the second half (the last one at the end)
    marks = [config.steps * (1 - k / (2 * config.xi_checkpoints)) for k in range(config.xi_checkpoints)][::-1]
    while t_env < config.steps:
        if checks < len(marks) - 1 and t_env >= marks[checks] and len(run.buffer) >= c.batch_size:
            total = total + mean_influence(run, critics, config.xi_batches, config.pair_last_action)
            checks += 1
        epsilon = epsilon_at(t_env, c.epsilon_start, c.epsilon_finish, c.epsilon_anneal_steps)
        actor.reset(c.num_envs)
        if epsilon >= 1 and run.env.continuous:
            episodes = collect_episodes(
                run.env, lambda obs, s, t: run.env.uniform_actions(obs.shape[:2], run.generator)
            )
        elif epsilon >= 1:  # uniform play: the learners' choice would be discarded, so skip their net
            episodes = collect_episodes(
                run.env, lambda obs, s, t: exploration_draws(obs.shape[:2], A, run.generator, obs.device)[1]
            )
        else:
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
            if learners_matter:
                run.learner.update(batch, run.generator)
            for k in range(config.pair_updates):
                if k:
                    batch = run.buffer.sample(c.batch_size, run.generator)
                steps = Steps.of(batch.mask)
                inputs = run.learner.inputs.episodes(batch.obs, batch.actions)
                seen = pair_inputs(batch, inputs, config.pair_last_action)
                rows = Steps.rows(seen, steps.taken)  # [V, N, in]
                actions = Steps.rows(batch.actions, steps.taken_flat)  # [V, N] or [V, N, D]
                targets = pair_targets(
                    run, target, batch, steps, inputs, config.pair_policy, config.pair_last_action
                )
                loss = pair_td_loss(critics.taken(rows, actions), targets)
                optimiser.zero_grad(set_to_none=True)
                apply_gradients(loss, "the pair critic loss", optimiser, params, c.grad_norm_clip)
                soft_update(target, critics, rate)
    total = total + mean_influence(run, critics, config.xi_batches, config.pair_last_action)
    return total / (checks + 1), t_env


@torch.no_grad()
def mean_influence(run: Run, critics: torch.nn.Module, batches: int, last_action: bool = True) -> Tensor:
    """``[P]``: each pair's xi_ij, the mean of its influence over the steps of ``batches`` replay batches."""
    total, count = torch.zeros(critics.pairs.shape[0], dtype=torch.float64, device="cpu"), 0
    for _ in range(batches):
        batch = run.buffer.sample(run.config.batch_size, run.generator)
        steps = Steps.of(batch.mask)
        inputs = run.learner.inputs.episodes(batch.obs, batch.actions)
        rows = Steps.rows(pair_inputs(batch, inputs, last_action), steps.taken)
        total += critics.spread(rows, run.generator).double().sum(1).cpu()
        count += rows.shape[0]
    return total / max(count, 1)


@dataclass(frozen=True)
class Discovery:
    xi: np.ndarray  # [N, N], zero diagonal, normalised as the config says
    wall_s: float
    env_steps: int
    raw: np.ndarray  # xi before normalisation
    # each pair's noise floor and significance, where the mode measures them (rollout)
    evidence: Evidence | None = None


def normalised(xi: np.ndarray, rule: str) -> np.ndarray:
    """``xi`` under the :data:`NORMALISE` rule ``rule`` (a row of zeros stays zeros)."""
    if rule == "none":
        return xi
    top = xi.max(axis=1, keepdims=True)
    return np.divide(xi, top, out=np.zeros_like(xi), where=top > 0)


def check_action_play(config: DiscoverConfig, env: Any) -> None:
    """Continuous actions have no greedy action for the pair critics to bootstrap from:
    there, critic mode needs uniform play valued as such (its defaults on such envs)."""
    if (
        env.continuous
        and config.mode != "rollout"
        and (config.pair_policy != "uniform" or config.epsilon_finish < 1)
    ):
        raise InvalidInput(
            f"discover: {config.env} has continuous actions ({env.action_text()}), where the pair "
            "critics value uniform play only: set pair_policy=uniform and epsilon_finish=1 (their "
            f"defaults there), not {config.pair_policy} and {config.epsilon_finish:g}"
        )


def discover(config: DiscoverConfig, show_progress: bool = True) -> Discovery:
    """The xi matrix of ``config.env``: xi[i, j] is agent j's influence on agent i's value."""
    torch.set_num_threads(config.threads)
    probe = make_env(config.env, **config.env_args)
    n = probe.n_agents
    pairs = ordered_pairs(n)
    start = time.perf_counter()
    check_action_play(config, probe)
    if config.mode == "rollout":
        budget = rollout_steps(
            n,
            action_choices(probe, config.action_samples),
            config.rollout_states,
            config.rollout_repeats,
            config.rollout_horizon,
        )
        taken = [0]
        with progress_bar(budget, f"discover {config.env} (rollout)", show_progress, unit="step") as bar:

            def advance(k: int) -> None:
                taken[0] += k
                bar.update(k)

            xi, evidence = rollout_xi(
                config.env,
                config.env_args,
                seed=config.seed,
                states=config.rollout_states,
                repeats=config.rollout_repeats,
                horizon=config.rollout_horizon,
                gamma=config.gamma,
                device=config.device,
                advance=advance,
                samples=config.action_samples,
            )
        return Discovery(
            normalised(xi, config.normalise), time.perf_counter() - start, taken[0], xi, evidence
        )
    runs = [pairs] if config.mode == "batched" else [pairs[p : p + 1] for p in range(len(pairs))]
    budget = config.steps * len(runs)
    with progress_bar(budget, f"discover {config.env} ({config.mode})", show_progress, unit="step") as bar:
        results = [train_pairs(config, run_pairs, config.seed, bar) for run_pairs in runs]
    values = torch.cat([v for v, _ in results])
    taken = sum(t for _, t in results)  # whole batches of episodes: a little over the budget
    xi = np.zeros((n, n))
    xi[pairs[:, 0].numpy(), pairs[:, 1].numpy()] = values.numpy()
    return Discovery(normalised(xi, config.normalise), time.perf_counter() - start, taken, xi)
