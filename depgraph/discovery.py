"""One discovery run: independent Q-learners fill a buffer while the pair critics learn xi.

``discover(config)`` returns the raw xi matrix (paper Section IV-B, Algorithm 2).  In
``batched`` mode every pair critic trains from the same replay batches in one grouped
network, so discovery costs about one training run.  ``sequential`` mode is Algorithm 2
as written: for each ordered pair, a fresh data-collecting run with its own independent
learners and that one pair's critic, for the same number of env steps (and so the same
number of updates per pair); it is kept for comparison.  ``rollout`` mode measures the
same xi on the simulator itself, by counterfactual rollouts, with no critics to learn
(``depgraph.rollouts``).  Every mode measures a noise floor beside xi
(``depgraph.significance``): the critic modes by placebo critics (``depgraph.critic_mode``),
rollout mode by a repeated copy.  The settings live in ``depgraph.discover_config``.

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
from depgraph.discover_config import DiscoverConfig, check_action_play
from depgraph.pair_critics import ordered_pairs
from depgraph.rollouts import action_choices, rollout_steps, rollout_xi
from depgraph.significance import Evidence, placebo_evidence
from groundwork.progress import progress_bar
from locfacmac.envs import make_env


@dataclass(frozen=True)
class Discovery:
    xi: np.ndarray  # [N, N], zero diagonal, normalised as the config says
    wall_s: float
    env_steps: int
    raw: np.ndarray  # xi before normalisation
    # each pair's noise floor and significance (None where the critics' floor was turned off)
    evidence: Evidence | None = None


def normalised(xi: np.ndarray, rule: str) -> np.ndarray:
    """``xi`` under the :data:`NORMALISE` rule ``rule`` (a row of zeros stays zeros)."""
    if rule == "none":
        return xi
    top = xi.max(axis=1, keepdims=True)
    return np.divide(xi, top, out=np.zeros_like(xi), where=top > 0)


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
    taken = sum(r.env_steps for r in results)  # whole batches of episodes: a little over the budget
    xi = np.zeros((n, n))
    xi[pairs[:, 0].numpy(), pairs[:, 1].numpy()] = torch.cat([r.xi for r in results]).numpy()
    evidence = None
    if config.critic_floor:
        rows = torch.cat([r.placebos[:, 0] for r in results]).cpu().numpy()
        placebo = torch.cat([r.placebo_xi for r in results]).numpy()
        return_var = np.mean([r.return_var for r in results], 0)
        scope = f"pair critics trained on {taken:,} env steps of play"
        evidence = placebo_evidence(xi, rows, placebo, return_var, scope)
    return Discovery(normalised(xi, config.normalise), time.perf_counter() - start, taken, xi, evidence)
