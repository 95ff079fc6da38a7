"""xi from learned pair critics (``batched`` and ``sequential`` modes, paper Algorithm 2),
with a placebo critic beside each pair critic for the noise floor.

Independent Q-learners (on continuous actions, uniform play) fill a replay buffer while
the pair critics q_i^j learn from it (``depgraph.pair_critics``).  With ``critic_floor``
placebo critics of (i, N + j) learn beside them (``placebos_per_agent`` per agent): agent
j as it was in another episode of the replay, at the same step (a ghost).  It sees that
episode's j and acts j's action there, so its history and actions hang together as j's
do (its next observation answers its action, which is what feeds a critic's spurious
a_j spread back through its bootstrap target), yet nothing it does reaches agent i.  A
placebo that kept j's history and drew another action instead was measured first: its
xi came out 3 to 20 times below that of carts without springs, because j's next
observation answers a_j and not the drawn action (BENCHMARKS.md, "Discovery you can
trust").  Where the ghosts come from is ``ghosts``.  "batch" (the default): each batch's
episodes are paired in order of length, each with one at least as long where there is
one.  "fixed": each episode has one partner for as long as both are held (the next slot
of the replay ring), as a real j is i's companion in every batch that draws the episode.
A critic learns its data's pairings by heart: on carts without springs the pair critics'
xi stood 2.2 to 3.6 times above that of "batch" ghosts, and 0.7 to 0.8 times that of
"fixed" ones, which are the right null but also raise the floor under real edges
(BENCHMARKS.md, "The critic modes' floor").  A ghost's rows past its own episode's last
step-but-one are left out of its critic's loss and xi, unless its episode outlasts i's.
The placebo critics are more groups of the same grouped network, trained on the same
batches and targets;
``depgraph.significance.placebo_evidence`` tests xi against them.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import Tensor

from depgraph.discover_config import DiscoverConfig
from depgraph.pair_critics import ContinuousPairCritics, PairCritics, pair_td_loss
from locfacmac.acting import AgentActor, epsilon_at, exploration_draws
from locfacmac.buffer import EpisodeBatch, EpisodeBuffer, collect_episodes
from locfacmac.envs import has_continuous_actions
from locfacmac.learners.common import Steps, apply_gradients, make_optimiser, soft_update
from locfacmac.train_config import resolve_train_config
from locfacmac.training import Run, build_run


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
        reserve = int(config.reward_reserve * config.buffer_episodes)
        buffer = EpisodeBuffer.for_env(run.env, config.buffer_episodes, reserve=reserve)
        run = dataclasses.replace(run, buffer=buffer)
    return run


def placebo_pairs(pairs: Tensor, n_agents: int, per_agent: int, one_pair: bool = False) -> Tensor:
    """``[M, 2]`` placebo critics (i, N + j) beside the critics of ``pairs``: a run of
    ``one_pair`` (sequential mode) gets that pair's; otherwise each agent i gets
    ``per_agent``, the ghosts of the agents after it (j = i + 1, i + 2, ... around the team)."""
    shift = torch.tensor([0, n_agents], device=pairs.device)
    if one_pair:
        return pairs + shift
    K = min(per_agent, n_agents - 1)
    i = torch.arange(n_agents, device=pairs.device).repeat_interleave(K)
    j = (i + 1 + torch.arange(K, device=pairs.device).repeat(n_agents)) % n_agents
    return torch.stack([i, j], 1) + shift


@dataclass(frozen=True)
class PairRun:
    """One run's figures: xi of its pairs ``[P]``, its placebo critics ``[M, 2]`` and
    their xi ``[M]`` (empty without ``critic_floor``), the variance of each agent's
    discounted return-to-go over the replay ``[N]``, and the env steps taken."""

    xi: Tensor
    placebos: Tensor
    placebo_xi: Tensor
    return_var: np.ndarray
    env_steps: int


def partners(mask: Tensor) -> Tensor:
    """``[B]``: for each episode of a batch, the episode its ghosts come from under
    ``ghosts="batch"``: the next longer one (or as long) in order of length, the longest
    taking the second longest."""
    lengths = mask.sum(1)
    order = torch.sort(lengths, descending=True, stable=True).indices
    partner = torch.empty_like(order)
    partner[order[1:]] = order[:-1]
    partner[order[0]] = order[1] if len(order) > 1 else order[0]
    return partner


@dataclass(frozen=True)
class PairView:
    """What the pair critics read of a batch: per-agent inputs ``[B, T+1, N', in]``,
    actions ``[B, T, N']`` and greedy actions ``[B, T+1, N']`` (or None), with N' = 2N
    where ghosts follow the real agents; ``ghost_steps [B, T]``: where a ghost's row counts."""

    seen: Tensor
    acted: Tensor
    greedy: Tensor | None
    ghost_steps: Tensor | None


def replay_draw(run: Run, config: DiscoverConfig) -> tuple[EpisodeBatch, EpisodeBatch | None]:
    """A replay batch and, with ``critic_floor`` and ``ghosts="fixed"``, each of its
    episodes' partner, the episode its ghosts come from
    (``EpisodeBuffer.sample_with_partners``); under ``ghosts="batch"`` the partners are
    found in the batch itself (:func:`partners`)."""
    if config.critic_floor and config.ghosts == "fixed":
        return run.buffer.sample_with_partners(run.config.batch_size, run.generator)
    return run.buffer.sample(run.config.batch_size, run.generator), None


def pair_view(
    batch: EpisodeBatch,
    partner: EpisodeBatch | None,
    run: Run,
    config: DiscoverConfig,
    targets: bool = True,
) -> PairView:
    """The pair critics' view of ``batch``: the learners' inputs (or the bare observations
    without ``pair_last_action``), the actions, the learners' greedy actions where
    ``targets`` are to be computed with them, and with ``critic_floor`` the ghosts, from
    the ``partner`` batch or, without one, from the batch's other episodes (module
    docstring)."""
    greedy_targets = targets and config.pair_policy == "greedy"

    def read(episodes: EpisodeBatch) -> tuple[Tensor, Tensor | None]:
        if not (config.pair_last_action or greedy_targets):
            return episodes.obs, None
        inputs = run.learner.inputs.episodes(episodes.obs, episodes.actions)
        greedy = None
        if greedy_targets:
            with torch.no_grad():  # the targets' actions: no gradient flows to the learners
                greedy = run.learner.policy.unroll(inputs, episodes.input_lengths).argmax(-1)  # [B, T+1, N]
        return (inputs if config.pair_last_action else episodes.obs), greedy

    seen, greedy = read(batch)
    if not config.critic_floor:
        return PairView(seen, batch.actions, greedy, None)
    lengths = batch.mask.sum(1)
    if partner is None:  # the batch's own episodes: index what is already read
        other = partners(batch.mask)
        theirs_seen, theirs_acted, theirs = seen[other], batch.actions[other], lengths[other]
        theirs_greedy = greedy[other] if greedy is not None else None
    else:
        theirs_seen, theirs_greedy = read(partner)
        theirs_acted, theirs = partner.actions, partner.mask.sum(1)
    t = torch.arange(batch.mask.shape[1], device=lengths.device)[None, :]
    # a ghost counts while its episode runs on past the step, or outlasts this one
    counts = (t + 1 < theirs[:, None]) | (theirs >= lengths)[:, None]
    return PairView(
        torch.cat([seen, theirs_seen], 2),
        torch.cat([batch.actions, theirs_acted], 2),
        torch.cat([greedy, theirs_greedy], 2) if greedy is not None else None,
        (counts & batch.mask.bool()).to(batch.mask.dtype),
    )


def row_weights(view: PairView, steps: Steps, n_pairs: int, n_critics: int) -> Tensor | None:
    """``[P', V]``: 1 for the pair critics' rows, the ghosts' ``ghost_steps`` for the placebos'."""
    if view.ghost_steps is None:
        return None
    ghost = Steps.rows(view.ghost_steps, steps.taken_flat)  # [V]
    real = torch.ones(n_pairs, ghost.shape[0], device=ghost.device)
    return torch.cat([real, ghost[None].expand(n_critics - n_pairs, -1)])


@torch.no_grad()
def pair_targets(
    run: Run,
    target: torch.nn.Module,
    batch: EpisodeBatch,
    steps: Steps,
    view: PairView,
    policy: str,
    stop_at_end: bool = True,
) -> Tensor:
    """``y [P, V]``: agent i's local reward plus the discounted target q_i^j at the next
    step, where i and j take their independent learners' greedy actions (``policy``
    "greedy"; a ghost takes its own episode's) or the mean over all their action pairs
    ("uniform": the value of uniformly random play, expected SARSA; on uniform data it is
    on-policy and needs no learner).  Without ``stop_at_end`` the episode's end is
    bootstrapped through, as a truncation is."""
    after = steps.taken + 1  # the step after each taken one, same episode
    seen_next = Steps.rows(view.seen, after)
    pairs = target.pairs
    if policy == "uniform":
        nxt = target.uniform_value(seen_next, run.generator)  # [P, V]
    else:
        q_next = target(seen_next)  # [P, V, A, A]
        g = Steps.rows(view.greedy, after)  # [V, N']
        A = q_next.shape[-1]
        index = g.index_select(1, pairs[:, 0]).t() * A + g.index_select(1, pairs[:, 1]).t()  # [P, V]
        nxt = q_next.reshape(*q_next.shape[:2], A * A).gather(-1, index[..., None]).squeeze(-1)  # [P, V]
    rewards = Steps.rows(batch.rewards, steps.taken_flat).index_select(1, pairs[:, 0]).t()  # [P, V]
    if stop_at_end:
        nxt = nxt * (1 - Steps.rows(batch.terminated, steps.taken_flat)[None, :])
    return rewards + run.config.gamma * nxt


def pair_critics(run: Run, pairs: Tensor, in_dim: int, config: DiscoverConfig) -> torch.nn.Module:
    """The critics of ``pairs`` for ``run``'s env: tables over discrete action pairs, or
    the continuous ones (``action_samples`` draws per state)."""
    env = run.env
    if env.continuous:
        return ContinuousPairCritics(
            pairs, in_dim, env.action_dim, env.action_bound, config.action_samples, config.hidden
        )
    return PairCritics(pairs, in_dim, env.n_actions, config.hidden)


def behaviour(run: Run, actor: AgentActor, epsilon: float) -> Any:
    """The act function of data collection: epsilon-greedy play by the learners, or
    uniform play (epsilon 1, always on continuous actions), where the learners' choice
    would be discarded, so their net is skipped."""
    env, A, generator = run.env, run.task.n_actions, run.generator
    if env.continuous:
        return lambda obs, s, t: env.uniform_actions(obs.shape[:2], generator)
    if epsilon >= 1:
        return lambda obs, s, t: exploration_draws(obs.shape[:2], A, generator, obs.device)[1]
    return lambda obs, s, t: actor(obs, epsilon, generator)


def some_steps(steps: Steps, rows: int, generator: torch.Generator) -> Steps:
    """``rows`` of the batch's steps drawn without replacement (all of them where ``rows`` is
    0 or not fewer): the pair critics are feed-forward, so any set of steps is a batch, and
    a whole batch of long episodes costs every critic thousands of rows per update."""
    V = steps.taken.shape[0]
    if not rows or rows >= V:
        return steps
    pick = torch.randperm(V, generator=generator, device="cpu")[:rows].to(steps.taken.device)
    return dataclasses.replace(steps, taken=steps.taken[pick], taken_flat=steps.taken_flat[pick])


def train_pairs(
    config: DiscoverConfig, pairs: Tensor, seed: int, bar: Any = None, one_pair: bool = False
) -> PairRun:
    """Collect ``config.steps`` env steps while training the learners and the critics of
    ``pairs`` (and placebo critics, with ``critic_floor``; ``one_pair``: sequential mode's
    run of one pair); xi is each critic's mean influence over ``xi_batches`` replay batches,
    averaged over ``xi_checkpoints`` points of the second half of training (the critics'
    a_j spread jitters from update to update; the average steadies it)."""
    run = learner_run(config, seed)
    c = run.config
    N = run.env.n_agents
    placebos = (
        placebo_pairs(pairs, N, config.placebos_per_agent, one_pair) if config.critic_floor else pairs[:0]
    )
    critic_pairs = torch.cat([pairs, placebos])
    in_dim = run.learner.inputs.width if config.pair_last_action else run.env.obs_dim
    critics = pair_critics(run, critic_pairs, in_dim, config).to(config.device)
    target = copy.deepcopy(critics).requires_grad_(False)
    params = list(critics.parameters())
    optimiser = make_optimiser(params, "adam", config.pair_lr)
    rate = config.pair_target_rate
    actor = AgentActor(run.learner.policy, run.learner.inputs)
    # the learners act only through epsilon-greedy play and greedy pair targets: with neither,
    # training them would change nothing but the time taken
    learners_matter = config.pair_policy == "greedy" or min(c.epsilon_start, c.epsilon_finish) < 1
    t_env, checks, total = 0, 0, 0
    # measure xi at evenly spaced points of the second half (the last one at the end)
    marks = [config.steps * (1 - k / (2 * config.xi_checkpoints)) for k in range(config.xi_checkpoints)][::-1]
    while t_env < config.steps:
        if checks < len(marks) - 1 and t_env >= marks[checks] and len(run.buffer) >= c.batch_size:
            total = total + mean_influence(run, critics, config, pairs.shape[0])
            checks += 1
        epsilon = epsilon_at(t_env, c.epsilon_start, c.epsilon_finish, c.epsilon_anneal_steps)
        actor.reset(c.num_envs)
        episodes = collect_episodes(run.env, behaviour(run, actor, epsilon))
        run.buffer.insert(episodes)
        done = int(episodes.mask.sum())
        t_env += done
        if bar is not None:
            bar.update(done)
        if len(run.buffer) < c.batch_size:
            continue
        for _ in range(config.updates_per_iteration):
            batch, partner = replay_draw(run, config)
            if learners_matter:
                run.learner.update(batch, run.generator)
            for k in range(config.pair_updates):
                if k:
                    batch, partner = replay_draw(run, config)
                steps = some_steps(Steps.of(batch.mask), config.pair_rows, run.generator)
                view = pair_view(batch, partner, run, config)
                rows = Steps.rows(view.seen, steps.taken)  # [V, N', in]
                actions = Steps.rows(view.acted, steps.taken_flat)  # [V, N'] or [V, N', D]
                targets = pair_targets(
                    run, target, batch, steps, view, config.pair_policy, config.pair_stop_at_end
                )
                weights = row_weights(view, steps, pairs.shape[0], critic_pairs.shape[0])
                loss = pair_td_loss(critics.taken(rows, actions), targets, weights)
                optimiser.zero_grad(set_to_none=True)
                apply_gradients(loss, "the pair critic loss", optimiser, params, c.grad_norm_clip)
                soft_update(target, critics, rate)
    total = (total + mean_influence(run, critics, config, pairs.shape[0])) / (checks + 1)
    P = pairs.shape[0]
    return PairRun(total[:P], placebos, total[P:], return_variance(run, config), t_env)


@torch.no_grad()
def mean_influence(run: Run, critics: torch.nn.Module, config: DiscoverConfig, n_pairs: int) -> Tensor:
    """``[P']``: each critic's xi, the mean of its influence over the steps of ``xi_batches``
    replay batches (a placebo's over the rows where its ghost counts); the first
    ``n_pairs`` critics are the pair critics."""
    P = critics.pairs.shape[0]
    total, count = (torch.zeros(P, dtype=torch.float64, device="cpu") for _ in range(2))
    for _ in range(config.xi_batches):
        batch, partner = replay_draw(run, config)
        steps = Steps.of(batch.mask)
        view = pair_view(batch, partner, run, config, targets=False)
        spread = critics.spread(Steps.rows(view.seen, steps.taken), run.generator).double()  # [P', V]
        weights = row_weights(view, steps, n_pairs, P)
        weights = torch.ones_like(spread) if weights is None else weights.double()
        total += (spread * weights).sum(1).cpu()
        count += weights.sum(1).cpu()
    return total / count.clamp(min=1)


@torch.no_grad()
def return_variance(run: Run, config: DiscoverConfig) -> np.ndarray:
    """``[N]``: the variance over ``xi_batches`` replay batches' steps of each agent's
    discounted return-to-go, the scale that ``Evidence.relative`` puts xi on."""
    values = []
    for _ in range(config.xi_batches):
        batch = run.buffer.sample(run.config.batch_size, run.generator)
        rewards, mask = batch.rewards.double(), batch.mask.double()
        to_go = torch.zeros_like(rewards[:, 0])
        returns = torch.zeros_like(rewards)
        for t in reversed(range(rewards.shape[1])):
            to_go = rewards[:, t] + config.gamma * mask[:, t, None] * to_go
            returns[:, t] = to_go
        values.append(returns[mask.bool()].cpu())
    return torch.cat(values).var(0, unbiased=False).numpy()
