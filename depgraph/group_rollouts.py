"""xi by group rollouts: rollout mode's design for large teams (``rollout_design="group"``).

The one-at-a-time design (``depgraph.rollouts``) varies one agent j's first action at a
time, so its env steps grow with N: N x states x A(A + 1) worlds' copies, 30.7M steps of
100 robots on bcn 10 x 10.  Here every copy moves a random group of agents at once, and all
N(N - 1) pairs are read from the same copies, so the steps do not grow with N.

From each of ``states`` sampled states (drawn as in the one-at-a-time design), ``worlds``
random continuations are run.  A world's copies share every random number after the first
action (common random numbers), as there: a base copy, whose first actions are uniform;
``copies`` copies in each of which every agent's first action is changed, with probability
q, to another value (continuous actions: a fresh uniform draw); and a repeat of the base,
in which nothing any agent chose differs (the env's own noise).

The test, for agent i and agent j, over the changed copies in which i itself kept its
action: in c of them i's discounted return moved (by more than it moved in the world's
repeat), and j was among the moved agents in c1 of those.  Where j does not affect i,
whether j was moved is drawn independently of everything that moved i's return, so
c1 ~ Binomial(c, q) exactly, however many other agents reach i; the p-value is
P(Binomial(c, q) >= c1), and Holm's correction over the pairs follows
(``depgraph.significance``).  In a simulator whose copies share every random number a
pair with no effect has c1 at about q c, and the few worlds where a true neighbour acts
put c1 near c.

xi_ij is the mean squared change of G_i over the copies that moved j, less that over the
copies that did not (i kept in both), times (A - 1) / (2A): a_j's Var of i's expected
return, as in the one-at-a-time design, but averaged over a_i (the base copy's a_i is
uniform) where that design takes the max over a_i.  The group's size trades tests per copy
against other agents moving i in the same copy: q = ``group_size`` / N, at most
:data:`MAX_SHARE` (BENCHMARKS.md, "Rollout discovery at 100 agents").
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.stats
import torch
from torch import Tensor

from depgraph.rollouts import StateCopies, roll_forward, sample_states
from depgraph.significance import GROUP_TEST, Evidence, holm, zero_diagonal
from locfacmac.envs import make_env
from locfacmac.envs.base import VecEnv

# Agent-copies in one env call: bounds the [copies, pairs] temporaries of a large team's
# step (bcn's 784 cover pairs at 100 robots), not the result.
MAX_AGENT_COPIES = 1 << 20
# q's ceiling: bcn 4 x 4 (2,048 states) found 40 of its 42 edges at q 0.5, all at 0.3
MAX_SHARE = 0.3


def group_share(n_agents: int, group_size: float) -> float:
    """q, the chance that a changed copy moves a given agent."""
    return min(group_size / n_agents, MAX_SHARE)


def group_steps(states: int, worlds: int, copies: int, horizon: int) -> int:
    """The env-step budget: every state, world, copy (with the base and the repeat) and step."""
    return states * worlds * (copies + 2) * horizon


class GroupSums:
    """Running sums over the changed copies, per ordered pair ``[N, N]`` (i, j)."""

    def __init__(self, n_agents: int) -> None:
        N = n_agents
        self.moved_with_j, self.with_j, self.without_j = (np.zeros((N, N)) for _ in range(3))
        self.sq_with, self.sq_without, self.sq2_with, self.sq2_without = (np.zeros((N, N)) for _ in range(4))
        self.moved, self.noise, self.worlds = np.zeros(N), np.zeros(N), 0
        self.g, self.g2 = np.zeros(N), np.zeros(N)

    def add(self, base: Tensor, changed: Tensor, repeat: Tensor, member: Tensor) -> None:
        """Returns of M worlds' base ``[M, N]``, changed copies ``[M, K, N]`` and repeat
        ``[M, N]``; ``member [M, K, N]``: the agents each changed copy moved."""
        N = base.shape[-1]
        change = changed - base[:, None]
        scale = base.pow(2).mean(0).sqrt() + 1e-30  # [N]: ties within rounding
        # moved by more than the repeat shows the env's own noise moving it in that world
        moved = (change.abs() > (repeat - base).abs()[:, None] + 1e-9 * scale).reshape(-1, N)
        d = change.reshape(-1, N)
        j_in = member.reshape(-1, N).double()
        i_kept = j_out = 1 - j_in  # per row and agent: it kept its first action
        kept_moved = moved.double() * i_kept
        d2 = d * d * i_kept
        self.moved_with_j += (kept_moved.T @ j_in).numpy()
        self.moved += kept_moved.sum(0).numpy()
        self.with_j += (i_kept.T @ j_in).numpy()
        self.without_j += (i_kept.T @ j_out).numpy()
        self.sq_with += (d2.T @ j_in).numpy()
        self.sq_without += (d2.T @ j_out).numpy()
        self.sq2_with += ((d2 * d2).T @ j_in).numpy()
        self.sq2_without += ((d2 * d2).T @ j_out).numpy()
        self.noise += (repeat - base).pow(2).sum(0).numpy()
        self.worlds += base.shape[0]
        self.g += base.sum(0).numpy()
        self.g2 += base.pow(2).sum(0).numpy()


def group_xi(
    env_name: str,
    env_args: dict,
    *,
    seed: int,
    states: int,
    worlds: int,
    copies: int,
    group_size: float,
    horizon: int,
    gamma: float,
    advance: Callable[[int], None] | None = None,
    device: str = "cpu",
) -> tuple[np.ndarray, Evidence]:
    """``xi [N, N]`` (zero diagonal) and its :class:`Evidence` by the group design (the
    module docstring).  ``advance(k)`` is told of every ``k`` env steps taken."""
    generator = torch.Generator().manual_seed(seed)
    source = make_env(env_name, num_envs=states, seed=seed, device=device, **env_args)
    start = sample_states(source, generator)
    N = source.n_agents
    q = group_share(N, group_size)
    per_state = worlds * (copies + 2)
    chunk = max(1, MAX_AGENT_COPIES // (per_state * N))
    state_copies = StateCopies(env_name, env_args, start, per_state, seed, device)
    sums = GroupSums(N)
    for lo in range(0, states, chunk):
        rows = torch.arange(lo, min(lo + chunk, states), device=source.device)
        S = len(rows)
        env = state_copies.of(rows)
        returns, member = group_returns(env, S, worlds, copies, q, horizon, gamma, generator, advance)
        M = S * worlds
        returns = returns.double().reshape(M, copies + 2, N)
        sums.add(returns[:, 0], returns[:, 1:-1], returns[:, -1], member.reshape(M, copies, N))
    return evidence_of(
        sums, source, q, f"{states} sampled states, {worlds} worlds of {copies} group copies each"
    )


def group_returns(
    env: VecEnv,
    S: int,
    worlds: int,
    copies: int,
    q: float,
    horizon: int,
    gamma: float,
    generator: torch.Generator,
    advance: Callable[[int], None] | None,
) -> tuple[Tensor, Tensor]:
    """Roll ``env`` (``S`` states x ``worlds`` x (base, ``copies`` changed, repeat), in that
    order) ``horizon`` steps: the discounted local returns ``[S, W, copies + 2, N]`` and
    which agents each changed copy moved, ``[S, W, copies, N]`` bool."""
    N, dev = env.n_agents, env.device
    member = torch.rand(S, worlds, copies, N, generator=generator, device=generator.device) < q
    if env.continuous:
        base = env.uniform_actions((S, worlds, 1, N), generator)
        fresh = env.uniform_actions((S, worlds, copies, N), generator)
        moved = torch.where(member[..., None], fresh, base)
    else:
        A = env.n_actions
        base = torch.randint(0, A, (S, worlds, 1, N), generator=generator, device=generator.device)
        shift = torch.randint(
            1, max(A, 2), (S, worlds, copies, N), generator=generator, device=generator.device
        )
        moved = (base + shift * member).remainder(A)
    first = torch.cat([base, moved, base], 2).to(dev)
    returns = roll_forward(env, first, horizon, gamma, generator, advance)
    return returns.cpu(), member.cpu()


def evidence_of(sums: GroupSums, env: VecEnv, q: float, scope: str) -> tuple[np.ndarray, Evidence]:
    """xi and the test of the module docstring from the sums."""
    # a_j's squared change over two of its values is 2 Var x A / (A - 1) (2 Var where continuous)
    factor = 0.5 if env.continuous else (env.n_actions - 1) / (2 * env.n_actions)
    n_with, n_without = np.maximum(sums.with_j, 1), np.maximum(sums.without_j, 1)
    mean_with, mean_without = sums.sq_with / n_with, sums.sq_without / n_without
    var_with = np.maximum(sums.sq2_with / n_with - mean_with**2, 0.0)
    var_without = np.maximum(sums.sq2_without / n_without - mean_without**2, 0.0)
    xi = zero_diagonal(np.maximum(mean_with - mean_without, 0.0) * factor)
    moved = sums.moved[:, None]
    p = np.where(
        sums.moved_with_j > 0,
        scipy.stats.binom.sf(sums.moved_with_j - 1, np.broadcast_to(moved, xi.shape), q),
        1.0,
    )
    np.fill_diagonal(p, 1.0)
    W = max(sums.worlds, 1)
    return_var = np.maximum(sums.g2 / W - (sums.g / W) ** 2, 0.0)
    noise_xi = factor * sums.noise / W  # the repeat's squared change: what the env's own noise shows
    evidence = Evidence(
        floor=zero_diagonal(np.broadcast_to(noise_xi[:, None], xi.shape)),
        p=p,
        p_adjusted=holm(p),
        return_var=return_var,
        details={
            "se": zero_diagonal(factor * np.sqrt(var_with / n_with + var_without / n_without)),
            "moved": zero_diagonal(sums.moved_with_j / n_with),
            "moved_without": zero_diagonal((moved - sums.moved_with_j) / n_without),
        },
        test=GROUP_TEST,
        scope=scope,
    )
    return xi, evidence
