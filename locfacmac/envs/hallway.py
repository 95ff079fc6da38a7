"""Group Hallway (paper Section V-A-1), vectorised over copies.

Each agent lives on its own chain of positions ``0..L_i``; position 0 is the goal and
episodes start at a uniform position in ``1..L_i``.  Actions: 0 = stay, 1 = one step
towards the goal, 2 = one step away (clamped to the chain).

A reward group scores +1, split equally among its members, when all its members are at
the goal after the same step.  A member at the goal while a teammate is not
disqualifies the group for the rest of the episode.  If two or more groups would score
on the same step, all of them are held back: their members stay where they were and
nothing is paid (``hold_back=false`` turns this rule off, so that groups never interact).
Members of a group that scored or failed are inactive: they no longer
move.  The episode terminates once every group has scored or failed and is truncated at
``episode_limit``.

Observation of agent i: one-hot position over ``0..max_i L_i`` and a 0/1 "still active"
flag; the global state is all observations side by side.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import networkx as nx
import numpy as np
import torch
from torch import Tensor

from groundwork.configs import positive_int
from groundwork.cover import cover_problems
from groundwork.errors import InvalidInput
from locfacmac.envs.base import VecEnv
from locfacmac.envs.drawing import colour, figure_to_array, new_figure

PAPER_GROUPS = ((0, 1), (2, 3), (4, 5), (6, 7, 8), (9, 10, 11))

# The paper's table for the Hallway column: epsilon anneal time, batch size (episodes) and
# the critic/mixer learning rate.
TRAIN_DEFAULTS = {"epsilon_anneal_steps": 100_000, "batch_size": 64, "critic_lr": 0.0005}
# The tuned profile here (BENCHMARKS.md, "Learning"): with the time inputs and signed
# critic mixers, whole episodes in batches of 32 and exploration annealed over 10k steps
# got above "everyone walks" on the 2 x 2 hallway most consistently and soonest.  Past
# about 1.5 of 2, a group's way to arrive together from every start is a change both
# members must make, worth nothing to either alone while its partner never makes it: each
# actor's gradient towards it is proportional to the chance that its partner already does.
# The actor-critic's logit penalty of 0.05 (FACMAC's 0.001) keeps the actors stochastic
# enough, and exploring per group lets the critics see both members deviate together:
# together they took Loc-FACMAC to the maximum on 4 of 5 seeds within 50k steps (0 of 5
# before, 3 of 5 with the penalty alone).
TUNED_DEFAULTS = {
    "batch_size": 32,
    "epsilon_anneal_steps": 10_000,
    "actor_logit_reg": 0.05,
    "exploration": "block",
}
# Discovery: a group scores only when all its members reach the goal on the same step.
# Under uniform play a 3-agent group does so about 4.7 times per 100,000 env steps (a
# 2-agent group about 110 times), and learners that walk straight to the goal never make
# it score, so the 3-agent groups' rows of xi stayed exactly 0.  Uniform play on 64 copies
# at once collects ten times the data per update; the replay keeps the rewarding
# episodes; rows are scaled to one another (12 agents: ROC AUC 0.37 -> see BENCHMARKS.md).
DISCOVER_DEFAULTS = {
    "pair_policy": "uniform",
    "epsilon_finish": 1.0,
    "num_envs": 64,
    "steps": 400_000,
    "reward_reserve": 0.5,
    "normalise": "row",
    # rollout mode: a group's member changes the others' return only when the group can
    # still arrive within the horizon, in a few worlds of a few states; 256 states left
    # 6 of the 12-agent hallway's 9 edges below the noise floor, 4,096 clear all of them
    # (f1 1 on seeds 0-4, about 9 s; BENCHMARKS.md, "Discovery you can trust")
    "rollout_states": 4096,
    # the group design (above 12 agents): at its 2,048 states the 48-agent hallway kept 14
    # of 36 edges; 16,384 states with 4 agents moved per copy keep them (BENCHMARKS.md,
    # "Rollout discovery at 100 agents"): fewer moved leave more copies where one member
    # alone changes whether its group arrives together
    "group_states": 16384,
    "group_size": 4.0,
}

ACTIVE, SCORED, FAILED = 0, 1, 2


@dataclass(frozen=True)
class HallwayConfig:
    """Hallway layout.  Defaults are the paper's: 12 agents in 5 groups, 300 steps.

    ``n_agents`` may be left out when ``groups`` is given (it is then the number of
    agents the groups cover); ``groups`` left out means the paper's groups for 12
    agents, repeated for every 12 more (48 agents: 20 groups of 2 and 3), and
    consecutive pairs otherwise (the last group takes an odd agent).
    ``chain_length`` is one length for every agent or one per agent.  ``hold_back``
    false lets groups that arrive on the same step all score: groups then never interact,
    and one-agent groups make a task with no dependency at all (discovery's null).
    """

    n_agents: int | None = None
    groups: tuple[tuple[int, ...], ...] | None = None
    chain_length: int | tuple[int, ...] = 4
    episode_limit: int = 300
    hold_back: bool = True

    def __post_init__(self) -> None:
        # JSON and YAML give lists; the config is frozen and keeps tuples.
        if isinstance(self.groups, list):
            groups = tuple(tuple(g) if isinstance(g, list) else g for g in self.groups)
            object.__setattr__(self, "groups", groups)
        if isinstance(self.chain_length, list):
            object.__setattr__(self, "chain_length", tuple(self.chain_length))

    @property
    def agents(self) -> int:
        if self.n_agents is not None:
            return self.n_agents
        if self.groups is not None:
            return sum(len(g) for g in self.groups)
        return 12

    @property
    def reward_groups(self) -> tuple[tuple[int, ...], ...]:
        if self.groups is not None:
            return tuple(tuple(sorted(g)) for g in self.groups)
        n = self.agents
        if n % 12 == 0:  # the paper's layout, once per 12 agents (48: 20 groups)
            return tuple(tuple(a + k for a in g) for k in range(0, n, 12) for g in PAPER_GROUPS)
        pairs = [(i, i + 1) for i in range(0, n - 1, 2)]
        if n % 2:
            pairs = pairs[:-1] + [(n - 3, n - 2, n - 1)] if pairs else [(0,)]
        return tuple(pairs)

    @property
    def chain_lengths(self) -> tuple[int, ...]:
        if isinstance(self.chain_length, tuple):
            return self.chain_length
        return (self.chain_length,) * self.agents

    def validate(self) -> None:
        owner = "hallway"
        if self.groups is not None:
            self._validate_group_shapes(owner)
        positive_int(owner, "n_agents", self.agents)
        positive_int(owner, "episode_limit", self.episode_limit)
        if not isinstance(self.hold_back, bool):
            raise InvalidInput(f"{owner}: hold_back must be true or false, got {self.hold_back!r}")
        n = self.agents
        if self.groups is not None:
            repeated, unknown, missing = cover_problems(self.groups, n)
            if repeated:
                raise InvalidInput(f"{owner}: groups overlap: agents {repeated} are in two groups")
            if unknown:
                raise InvalidInput(f"{owner}: groups name agents {unknown} outside 0..{n - 1} (n_agents={n})")
            if missing:
                raise InvalidInput(f"{owner}: groups miss agents {missing}")
        lengths = self.chain_lengths
        if len(lengths) != n:
            raise InvalidInput(
                f"{owner}: chain_length must be one integer or one per agent ({n}), got {len(lengths)} values"
            )
        for length in lengths:
            positive_int(owner, "chain_length", length)

    def _validate_group_shapes(self, owner: str) -> None:
        groups = self.groups
        if not isinstance(groups, tuple) or not all(isinstance(g, tuple) for g in groups):
            raise InvalidInput(f"{owner}: groups must be a list of lists of agent indices, got {groups!r}")
        if any(len(g) == 0 for g in groups):
            raise InvalidInput(f"{owner}: groups contains an empty group")
        if any(isinstance(a, bool) or not isinstance(a, int) for g in groups for a in g):
            raise InvalidInput(f"{owner}: groups must hold integer agent indices, got {groups!r}")


class Hallway(VecEnv):
    """Group Hallway over ``num_envs`` copies (see the module docstring)."""

    name = "hallway"
    copy_state = {"_pos": 0, "group_status": 0, "agent_active": 0}
    n_actions = 3

    def __init__(self, config: HallwayConfig, num_envs: int, seed: int, **kwargs) -> None:
        super().__init__(num_envs, seed, **kwargs)
        self.config = config
        self.n_agents = config.agents
        self.episode_limit = config.episode_limit
        self.reward_groups = config.reward_groups
        dev = self.device
        N, G = self.n_agents, len(self.reward_groups)
        self.chain = torch.tensor(config.chain_lengths, dtype=torch.float32, device=dev)  # [N]
        self.max_chain = int(self.chain.max())
        self.obs_dim = self.max_chain + 2
        self.state_dim = N * self.obs_dim
        group_of = torch.empty(N, dtype=torch.long, device="cpu")
        for g, members in enumerate(self.reward_groups):
            group_of[list(members)] = g
        self.group_of = group_of.to(dev)  # [N]
        self.membership = torch.zeros(G, N, device=dev)  # [G, N]
        self.membership[self.group_of, torch.arange(N, device=dev)] = 1.0
        self.group_size = self.membership.sum(1)  # [G]
        # [G, N]: each member's cut of its group's +1, so rewards = scored @ payout.
        self.payout = self.membership / self.group_size[:, None]
        self._pos = torch.ones(num_envs, N, device=dev)  # [B, N] float positions, 0 = goal
        self.group_status = torch.zeros(num_envs, G, dtype=torch.long, device=dev)  # [B, G]
        self.agent_active = torch.ones(num_envs, N, device=dev)  # [B, N] 1.0 while its group plays
        # [B, G]: the groups the hold-back rule stopped on the last step, kept for diagnosis
        # (benchmarks/hallway_greedy.py) because nothing in the rewards tells it from a group
        # that never tried
        self.last_held = torch.zeros(num_envs, G, dtype=torch.bool, device=dev)
        # Flat offsets of each (copy, agent) row in an observation buffer [B * N * obs_dim].
        self._row_offsets = torch.arange(num_envs * N, device=dev) * self.obs_dim

    @property
    def physics_state(self) -> Tensor:
        """Positions ``[B, N]`` (int64), 0 = goal.  A copy: assign to change the state."""
        return self._pos.long()

    @physics_state.setter
    def physics_state(self, value: Tensor) -> None:
        value = torch.as_tensor(value, dtype=torch.long, device=self.device)
        if value.shape != self._pos.shape:
            raise InvalidInput(f"hallway: physics_state must have shape {list(self._pos.shape)}")
        if bool((value < 0).any()) or bool((value > self.chain).any()):
            raise InvalidInput("hallway: positions must lie on each agent's chain 0..L_i")
        self._pos = value.float()

    def _reset_copies(self, mask: Tensor) -> None:
        rows = mask.nonzero().squeeze(1)  # only the copies that restart draw numbers
        u = torch.rand(len(rows), self.n_agents, generator=self.generator, device=self.device)
        start = 1 + torch.minimum((u * self.chain).floor(), self.chain - 1)  # [R, N] in 1..L_i
        self._pos[rows] = start
        self.group_status[rows] = ACTIVE
        self.agent_active[rows] = 1.0

    def _advance(self, actions: Tensor, live: Tensor) -> tuple[Tensor, Tensor]:
        # Positions and flags are kept as float 0/1 arithmetic: on CPU these kernels are
        # several times faster than int64 comparisons and bool conversions.
        pos = self._pos  # [B, N], integral values
        a = actions.float()
        delta = a * (1.5 * a - 2.5)  # 0 -> 0 (stay), 1 -> -1 (towards goal), 2 -> +1 (away)
        moving = self.agent_active * live[:, None]  # [B, N] 0/1
        proposed = torch.minimum((pos + delta * moving).clamp_min(0), self.chain)
        at_goal = (1 - proposed).clamp_min(0) * moving  # positions are integers: 1 iff at 0
        arrived = at_goal @ self.membership.T  # [B, G] members at the goal
        group_moving = (self.group_status == ACTIVE) & live[:, None]
        complete = (arrived == self.group_size) & group_moving
        partial = (arrived > 0) & ~complete
        held = complete & (complete.sum(-1, keepdim=True) >= 2) & self.config.hold_back
        scored = complete & ~held
        self.last_held = held
        if bool(held.any()):
            back = held.float() @ self.membership  # [B, N] 1 for members of held groups
            proposed = proposed + back * (pos - proposed)
        self._pos = proposed
        self.group_status = self.group_status + scored.long() * SCORED + partial.long() * FAILED
        self.agent_active = self.agent_active * (1 - (scored | partial).float() @ self.membership)
        rewards = scored.float() @ self.payout  # [B, N]
        terminated = (self.group_status == ACTIVE).sum(-1) == 0
        return rewards, terminated

    def observe(self) -> Tensor:
        B, N, D = self.num_envs, self.n_agents, self.obs_dim
        obs = torch.zeros(B * N * D, device=self.device)
        obs.index_fill_(0, self._row_offsets + self._pos.reshape(-1).long(), 1.0)
        obs = obs.view(B, N, D)
        obs[..., -1] = self.agent_active
        return obs  # [B, N, obs_dim]: one-hot position, active flag

    def _state_from(self, obs: Tensor) -> Tensor:
        return obs.reshape(self.num_envs, self.state_dim)

    def true_graph(self) -> nx.Graph:
        # The groups, as in the paper.  The hold-back rule couples every pair of groups,
        # but only on the rare steps where two arrive together, and is left out; with
        # hold_back false the graph is exact.
        graph = nx.Graph()
        graph.add_nodes_from(range(self.n_agents))
        for members in self.reward_groups:
            graph.add_edges_from((a, b) for i, a in enumerate(members) for b in members[i + 1 :])
        return graph

    def render_frame(self, index: int = 0) -> np.ndarray:
        N = self.n_agents
        fig = new_figure(6.0, 0.8 + 0.35 * N)
        ax = fig.add_axes((0.2, 0.1, 0.76, 0.8))
        pos = self.physics_state[index].tolist()
        status = self.group_status[index].tolist()
        chain = self.chain.long().tolist()
        for i in range(N):
            g = int(self.group_of[i])
            ax.plot(range(chain[i] + 1), [i] * (chain[i] + 1), color="#cccccc", zorder=1)
            ax.scatter(range(chain[i] + 1), [i] * (chain[i] + 1), s=30, color="#dddddd", zorder=2)
            face = colour(g) if status[g] == ACTIVE else "white"
            edge = (colour(g), "#2ca02c", "#d62728")[status[g]]  # active, scored, failed
            ax.scatter([pos[i]], [i], s=160, facecolor=face, edgecolor=edge, linewidth=2.5, zorder=3)
        ax.axvline(0, color="#2ca02c", linewidth=3, alpha=0.4)
        ax.set_yticks(range(N), [f"agent {i} (g{int(self.group_of[i])})" for i in range(N)], fontsize=7)
        ax.set_xlabel("position (0 = goal)", fontsize=8)
        ax.set_xlim(-0.5, self.max_chain + 0.5)
        ax.invert_yaxis()
        scored = sum(s == SCORED for s in status)
        failed = sum(s == FAILED for s in status)
        ax.set_title(
            f"hallway  t={int(self.t[index])}  scored {scored}/{len(status)}  failed {failed}",
            fontsize=9,
        )
        return figure_to_array(fig)


def reference_policy(env: Hallway) -> Callable[[Tensor], Tensor]:
    """The maximum (ARCHITECTURE.md, "Reference policies"): group g arrives on step L + g, L the
    longest chain, each member waiting while more steps than its distance are left, so every
    group arrives alone and scores (where the episode is too short for that, the groups whose
    step lies beyond its end never arrive)."""
    N = env.n_agents
    longest = int(env.chain.max())
    arrival = torch.empty(N, dtype=torch.long, device=env.device)
    for g, members in enumerate(env.reward_groups):
        arrival[list(members)] = longest + g

    def act(obs: Tensor) -> Tensor:
        position = obs[..., :-1].argmax(-1)  # [B, N]
        left = arrival[None, :] - env.t[:, None]  # steps left until the group's arrival step
        return torch.where(position >= left, 1, 0).to(torch.long)  # 1: towards the goal, 0: stay

    return act
