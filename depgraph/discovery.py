"""One discovery run: independent Q-learners fill a buffer while the pair critics learn xi.

``discover(config)`` returns the raw xi matrix (paper Section IV-B, Algorithm 2).  In
``batched`` mode every pair critic trains from the same replay batches in one grouped
network, so discovery costs about one training run.  ``sequential`` mode is Algorithm 2
as written: for each ordered pair, a fresh data-collecting run with its own independent
learners and that one pair's critic, for the same number of env steps (and so the same
number of updates per pair); it is kept for comparison.  ``rollout`` mode measures the
same xi on the simulator itself, by counterfactual rollouts, with no critics to learn
(``depgraph.rollouts``; above ``LARGE_ABOVE`` agents by random groups of agents at
once, ``depgraph.group_rollouts``).  Every mode measures a noise floor beside xi
(``depgraph.significance``): the critic modes by placebo critics (``depgraph.critic_mode``),
rollout mode by a repeated copy.  The settings live in ``depgraph.discover_config``.

On teams of ``SCREEN_FROM`` agents or more the critic modes first screen the pairs by rollout
mode's test (``screen``) and train critics only for the pairs it leaves; the rest are
reported as not measured, and the critics' test corrects for the pairs it made.

On continuous actions the pair critics take the action pair as inputs
(``depgraph.pair_critics.ContinuousPairCritics``) and xi's max and variance run over
``action_samples`` sampled actions per state; there is no greedy action to bootstrap
from, so they value uniformly random play on uniformly random data (``pair_policy``
"uniform", ``epsilon_finish`` 1, the defaults there).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch

from depgraph.critic_mode import train_pairs
from depgraph.discover_config import ACTION_SAMPLES, DiscoverConfig, check_action_play, check_screen
from depgraph.group_rollouts import group_steps, group_xi
from depgraph.pair_critics import ordered_pairs
from depgraph.rollouts import action_choices, rollout_steps, rollout_xi
from depgraph.significance import Evidence, placebo_evidence
from groundwork.progress import progress_bar
from locfacmac.envs import make_env
from locfacmac.envs.base import VecEnv


@dataclass(frozen=True)
class Screen:
    """The rollout screen of the critic modes: each ordered pair's rollout p-value ``[N, N]``
    (uncorrected), the pairs given a critic (``p <= screen_p``), and what it cost."""

    p: np.ndarray
    measured: np.ndarray
    env_steps: int
    wall_s: float


@dataclass(frozen=True)
class Discovery:
    xi: np.ndarray  # [N, N], zero diagonal, normalised as the config says; 0 where not measured
    wall_s: float
    env_steps: int
    raw: np.ndarray  # xi before normalisation
    # each pair's noise floor and significance (None where the critics' floor was turned off)
    evidence: Evidence | None = None
    screen: Screen | None = None  # the critic modes' screen, where one ran


def normalised(xi: np.ndarray, rule: str) -> np.ndarray:
    """``xi`` under the :data:`NORMALISE` rule ``rule`` (a row of zeros stays zeros)."""
    if rule == "none":
        return xi
    top = xi.max(axis=1, keepdims=True)
    return np.divide(xi, top, out=np.zeros_like(xi), where=top > 0)


def measure_by_rollouts(
    config: DiscoverConfig, probe: VecEnv, samples: int, label: str, show_progress: bool
) -> tuple[np.ndarray, Evidence, int]:
    """Rollout mode's xi and evidence by ``config.rollout_design`` (``depgraph.rollouts``,
    ``depgraph.group_rollouts``), and the env steps they took (``probe``: one copy of the
    env, for its sizes)."""
    group = config.rollout_design == "group"
    if group:
        budget = group_steps(
            config.group_states, config.group_worlds, config.group_copies, config.rollout_horizon
        )
    else:
        budget = rollout_steps(
            probe.n_agents,
            action_choices(probe, samples),
            config.rollout_states,
            config.rollout_repeats,
            config.rollout_horizon,
        )
    taken = [0]
    with progress_bar(budget, label, show_progress, unit="step") as bar:

        def advance(k: int) -> None:
            taken[0] += k
            bar.update(k)

        common = dict(
            seed=config.seed, horizon=config.rollout_horizon, gamma=config.gamma, device=config.device
        )
        if group:
            xi, evidence = group_xi(
                config.env,
                config.env_args,
                states=config.group_states,
                worlds=config.group_worlds,
                copies=config.group_copies,
                group_size=config.group_size,
                advance=advance,
                **common,
            )
        else:
            xi, evidence = rollout_xi(
                config.env,
                config.env_args,
                states=config.rollout_states,
                repeats=config.rollout_repeats,
                advance=advance,
                samples=samples,
                **common,
            )
    return xi, evidence, taken[0]


def screen_pairs(config: DiscoverConfig, probe: VecEnv, show_progress: bool) -> Screen:
    """Which pairs get a critic: those whose rollout test (rollout mode's, at its settings)
    gives a p-value of at most ``screen_p`` before any correction.  The rollouts are data of
    their own, so the critics' test over the pairs it leaves is a fresh one."""
    start = time.perf_counter()
    _, evidence, taken = measure_by_rollouts(
        config, probe, ACTION_SAMPLES["rollout"], f"screen {config.env} (rollout)", show_progress
    )
    measured = evidence.p <= config.screen_p
    np.fill_diagonal(measured, False)
    return Screen(evidence.p, measured, taken, time.perf_counter() - start)


def discover(config: DiscoverConfig, show_progress: bool = True) -> Discovery:
    """The xi matrix of ``config.env``: xi[i, j] is agent j's influence on agent i's value."""
    torch.set_num_threads(config.threads)
    probe = make_env(config.env, **config.env_args)
    n = probe.n_agents
    start = time.perf_counter()
    check_action_play(config, probe)
    check_screen(config, probe)
    if config.mode == "rollout":
        label = f"discover {config.env} (rollout)"
        xi, evidence, taken = measure_by_rollouts(config, probe, config.action_samples, label, show_progress)
        return Discovery(normalised(xi, config.normalise), time.perf_counter() - start, taken, xi, evidence)
    pairs = ordered_pairs(n)
    screen = screen_pairs(config, probe, show_progress) if config.screen == "rollout" else None
    if screen is not None:
        pairs = pairs[torch.from_numpy(screen.measured[pairs[:, 0].numpy(), pairs[:, 1].numpy()])]
    runs = [pairs] if config.mode == "batched" else [pairs[p : p + 1] for p in range(len(pairs))]
    runs = [run for run in runs if len(run)]
    budget = config.steps * len(runs)
    one_pair = config.mode == "sequential"
    with progress_bar(budget, f"discover {config.env} ({config.mode})", show_progress, unit="step") as bar:
        results = [train_pairs(config, run_pairs, config.seed, bar, one_pair) for run_pairs in runs]
    taken = sum(r.env_steps for r in results)  # whole batches of episodes: a little over the budget
    xi = np.zeros((n, n))
    if results:
        xi[pairs[:, 0].numpy(), pairs[:, 1].numpy()] = torch.cat([r.xi for r in results]).numpy()
    screened = 0 if screen is None else screen.env_steps
    evidence = None
    if config.critic_floor:
        scope = f"pair critics trained on {taken:,} env steps of play"
        if screen is not None:
            scope += f" for the {len(pairs):,} pairs a rollout screen left of {n * (n - 1):,}"
            if not results:
                scope = f"a rollout screen of {n * (n - 1):,} ordered pairs, which left none for the pair critics,"
        if results:
            rows = torch.cat([r.placebos[:, 0] for r in results]).cpu().numpy()
            placebo = torch.cat([r.placebo_xi for r in results]).numpy()
            return_var = np.mean([r.return_var for r in results], 0)
        else:  # the screen left no pair: nothing was trained and nothing is tested
            rows, placebo, return_var = np.zeros(0, dtype=int), np.zeros(0), np.zeros(n)
        measured = None if screen is None else screen.measured
        evidence = placebo_evidence(xi, rows, placebo, return_var, scope, measured)
    wall = time.perf_counter() - start
    return Discovery(normalised(xi, config.normalise), wall, taken + screened, xi, evidence, screen)
