"""xi by counterfactual rollouts of the simulator (``--mode rollout``).

The same quantity as the pair critics estimate, ``xi_ij = E_s[max_{a_i} Var_{a_j}
q_i^j(s, a_i, a_j)]`` with q_i^j the expected discounted local return of agent i under
uniform play, but measured on the simulator instead of learned: every sampled state is
copied, agent j's first action is set to each of its values in turn, and the copies are
rolled forward ``horizon`` steps.

The copies that differ only in a_j share every other random number (common random
numbers: the other agents' actions at every step, j's own later actions), so a_j's
effect on G_i is measured without the noise of the rest of play.  Under uniform play
no agent reacts to another, so an agent that cannot reach i's reward within the horizon
gets exactly 0 rather than an estimation floor.  That is what the critics lacked on
bcn, where a neighbour changes i's return in only 1-5% of states (see BENCHMARKS.md).

For one j, ``worlds`` random continuations are run from each state; in them agent i's
first action takes each value equally often, so q_i^j(s, v, a_j) is the mean over the
worlds where a_i = v, and the max over v follows.  With continuous actions, the values
compared are ``samples`` actions drawn uniformly in the bounds for each state and agent:
q_i^j(s, v, c) for the sampled v of a_i and c of a_j, so xi is the max over the sampled
a_i of the variance over the sampled a_j.  Needs a simulator whose copies can be saved
and restored (``VecEnv.snapshot``/``restore``), which all built-in envs are.

Each world also runs one more copy, which repeats the first copy's a_j: what separates
their returns is the env's own noise, and ``depgraph.significance`` tests each pair's
effect against it (the noise floor; (A + 1) / A of the env steps).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from torch import Tensor

from depgraph.significance import Evidence, PairSums, evidence_from
from locfacmac.envs import make_env
from locfacmac.envs.base import VecEnv

MAX_COPIES = 1 << 16  # copies stepped in one call; bounds memory, not the result


def sample_states(env: VecEnv, generator: torch.Generator) -> dict[str, Tensor]:
    """A snapshot of each of ``env``'s copies at a uniformly drawn time of uniform play
    (a copy whose episode has just ended is taken one step later, in its next episode)."""
    env.reset()
    B = env.num_envs
    due = torch.randint(0, env.episode_limit, (B,), generator=generator, device=generator.device).to(
        env.device
    )
    states = env.snapshot()
    taken = torch.zeros(B, dtype=torch.bool, device=env.device)
    step = 0
    while not bool(taken.all()):
        rows = ((due <= step) & ~taken & ~env.ended).nonzero().squeeze(1)
        if len(rows):
            for name, value in env.snapshot(rows).items():
                states[name][rows] = value
            taken[rows] = True
        env.step_rewards(env.random_actions(generator))
        step += 1
    return states


class StateCopies:
    """``per_state`` copies of each sampled state of ``start`` (a :func:`sample_states`
    snapshot), for a chunk of its rows at a time: one env per chunk size, built once."""

    def __init__(
        self, env_name: str, env_args: dict, start: dict[str, Tensor], per_state: int, seed: int, device: str
    ):
        self.env_name, self.env_args, self.start, self.per_state = env_name, env_args, start, per_state
        self.seed, self.device = seed, device
        self.envs: dict[int, VecEnv] = {}

    def of(self, rows: Tensor) -> VecEnv:
        S = len(rows)
        if S not in self.envs:
            self.envs[S] = make_env(
                self.env_name,
                num_envs=S * self.per_state,
                seed=self.seed,
                device=self.device,
                autoreset_mode="disabled",
                **self.env_args,
            )
        env = self.envs[S]
        env.restore({k: v[rows].repeat_interleave(self.per_state, 0) for k, v in self.start.items()})
        return env


def rollout_steps(n_agents: int, n_actions: int, states: int, repeats: int, horizon: int) -> int:
    """The env-step budget: every state, intervened agent, world, a_j value (and the one
    repeated for the noise floor, :func:`intervened_returns`) and step (``n_actions``: the
    values each first action takes, :func:`action_choices`)."""
    return states * n_agents * repeats * n_actions * (n_actions + 1) * horizon


def action_choices(env: VecEnv, samples: int) -> int:
    """How many values an agent's first action takes: every one of a discrete env's, or
    ``samples`` drawn per state and agent where actions are continuous."""
    return samples if env.continuous else env.n_actions


def first_step_actions(env: VecEnv, choice: Tensor, candidates: Tensor | None) -> Tensor:
    """The actions of the choice indices ``choice [..., N]``: the indices themselves where
    actions are discrete, else the matching rows of ``candidates [S, N, K, D]`` (``choice``
    leads with the same S)."""
    if candidates is None:
        return choice
    S, N, K, D = candidates.shape
    flat = choice.reshape(S, -1, N)  # [S, M, N]
    picked = candidates[:, None].expand(S, flat.shape[1], N, K, D)
    picked = picked.gather(3, flat[..., None, None].expand(-1, -1, -1, 1, D)).squeeze(3)
    return picked.reshape(*choice.shape, D)


def rollout_xi(
    env_name: str,
    env_args: dict,
    *,
    seed: int,
    states: int,
    repeats: int,
    horizon: int,
    gamma: float,
    advance: Callable[[int], None] | None = None,
    device: str = "cpu",
    samples: int = 5,
) -> tuple[np.ndarray, Evidence]:
    """``xi [N, N]`` (zero diagonal) from ``states`` states, ``repeats * A`` worlds per
    state and intervened agent, ``horizon`` steps discounted by ``gamma``; A is the number
    of actions, or ``samples`` sampled values per state and agent where they are continuous.
    Beside it, each pair's noise floor and significance (``depgraph.significance``).
    ``advance(k)`` is told of every ``k`` env steps taken (a progress bar)."""
    generator = torch.Generator().manual_seed(seed)
    source = make_env(env_name, num_envs=states, seed=seed, device=device, **env_args)
    start = sample_states(source, generator)
    N, A = source.n_agents, action_choices(source, samples)
    worlds = repeats * A
    per_state = worlds * (A + 1)
    chunk = max(1, MAX_COPIES // per_state)
    copies = StateCopies(env_name, env_args, start, per_state, seed, device)
    sums = PairSums(N)
    for j in range(N):
        for lo in range(0, states, chunk):
            rows = torch.arange(lo, min(lo + chunk, states), device=source.device)
            S = len(rows)
            env = copies.of(rows)
            first, returns = intervened_returns(
                env, j, S, worlds, horizon, gamma, generator, advance, samples, repeat=True
            )
            main = returns[:, :, :A]
            sums.add(j, influence_of(first, main, A, repeats).double().cpu().numpy())
            other = torch.randint(1, A, (S, worlds), generator=generator, device=generator.device).to(
                env.device
            )
            changed = main.gather(2, other[..., None, None].expand(-1, -1, 1, N)).squeeze(2)  # [S, W, N]
            sums.add_tests(j, returns[:, :, 0], changed, returns[:, :, A], A, repeats)
            sums.add_returns(main.reshape(-1, N).double().cpu().numpy())
    xi = sums.x / states
    np.fill_diagonal(xi, 0.0)
    return xi, evidence_from(sums, states)


def intervened_returns(
    env: VecEnv,
    j: int,
    S: int,
    worlds: int,
    horizon: int,
    gamma: float,
    generator: torch.Generator,
    advance: Callable[[int], None] | None,
    samples: int = 5,
    repeat: bool = False,
) -> tuple[Tensor, Tensor]:
    """Roll ``env`` (``S`` states x ``worlds`` x each a_j, in that order) ``horizon`` steps.

    Returns the first actions ``[S, W, N]`` (each agent takes every value ``W / A``
    times over the worlds of a state) and the discounted local returns ``[S, W, A, N]``.
    With ``repeat`` each world has one more copy, last, whose a_j is the first copy's
    again (returns ``[S, W, A + 1, N]``): it differs from that copy in nothing any agent
    chose, so whatever separates their returns is the env's own noise (the noise floor).
    """
    N, A = env.n_agents, action_choices(env, samples)
    C = A + 1 if repeat else A  # copies per world
    dev = env.device
    # continuous: the values each agent's first action chooses among
    candidates = env.uniform_actions((S, N, A), generator) if env.continuous else None
    first = (
        torch.argsort(torch.rand(S, N, worlds, generator=generator, device=generator.device), -1)
        .remainder_(A)
        .transpose(1, 2)
        .to(dev)
    )
    values_of_j = torch.arange(C, device=dev).remainder_(A)  # the repeated copy takes value 0 again
    choice = first[:, :, None, :].repeat(1, 1, C, 1)
    choice[..., j] = values_of_j
    return first, roll_forward(
        env, first_step_actions(env, choice, candidates), horizon, gamma, generator, advance
    )


def roll_forward(
    env: VecEnv,
    first: Tensor,
    horizon: int,
    gamma: float,
    generator: torch.Generator,
    advance: Callable[[int], None] | None,
) -> Tensor:
    """The discounted local returns ``[S, W, C, N]`` of ``env``'s copies (``S`` states x
    ``W`` worlds x ``C`` copies, in that order) over ``horizon`` steps from the first
    actions ``first [S, W, C, N(, D)]``, under uniform play after it.  A world's copies
    share every later draw, so they differ only in their first actions."""
    S, W, C, N = first.shape[:4]
    dev = env.device
    returns = torch.zeros(S, W, C, N, device=dev)
    for t in range(horizon):
        if t == 0:
            actions = first
        elif env.continuous:
            actions = env.uniform_actions((S, W, 1, N), generator).expand(S, W, C, N, env.action_dim)
        else:
            draw = torch.randint(0, env.n_actions, (S, W, 1, N), generator=generator, device=generator.device)
            actions = draw.to(dev).expand(S, W, C, N)
        rewards, terminated, truncated = env.step_rewards(
            actions.reshape(-1, N, *actions.shape[4:]).contiguous()
        )
        returns += gamma**t * rewards.view(S, W, C, N)
        if advance is not None:
            advance(env.num_envs)
        if bool((terminated | truncated).all()):
            break
    return returns


def influence_of(first: Tensor, returns: Tensor, A: int, repeats: int) -> Tensor:
    """``[S, N]``: per state, max over v of Var over a_j of q_i(v, a_j), q the mean
    return over the worlds in which agent i's first action was v."""
    chosen = torch.nn.functional.one_hot(first, A).to(returns.dtype)  # [S, W, N, V]
    q = torch.einsum("swai,swiv->svai", returns, chosen) / repeats  # [S, V, A, N]
    return q.var(2, unbiased=False).amax(1)  # [S, N]
