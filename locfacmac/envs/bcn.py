"""Bounded cooperative navigation (paper Section V-A-3, after LOMAQ), vectorised over copies.

``rows x cols`` robots, each confined to its own square region of side ``region_size``
on a grid whose neighbouring regions overlap by ``overlap`` (so diagonal neighbours
share a corner square).  Each region holds one landmark, placed uniformly in it at the
start of an episode.  A landmark is covered by every robot within ``cover_radius`` of
it; each covered landmark pays +1 per step, split equally among the robots covering it.
With ``collision_penalty > 0`` each robot also pays that much per step for every other
robot closer than two robot radii.  Episodes are truncated at ``episode_limit`` and never
terminate earlier.

Motion is the particle dynamics of the multi-agent particle environments: velocity
damped by 0.25 per step, an acceleration of ``accel`` along the chosen axis, speed capped
at ``max_speed``, dt 0.1.  Five actions: 0 stay, 1 -x, 2 +x, 3 -y, 4 +y.  A robot that
meets its region's wall stops along that axis: robots never leave their regions.  With
``actions="continuous"`` each robot takes a 2-D velocity command (vx, vy), each in
[-max_speed, max_speed], which becomes its velocity for the step after being scaled down
to at most ``max_speed`` in length (no damping or acceleration in between).

Observation of robot i (positions relative to robot i, in units of ``region_size``):
own position relative to its region's centre, own velocity, own landmark, and for each
of the 8 neighbouring grid cells (W, E, S, N and the diagonals) that cell's robot and
landmark plus a 0/1 "cell exists" flag: ``6 + 8 * 5 = 46`` values.  The global state
is every robot's position, velocity and landmark.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import networkx as nx
import numpy as np
import torch
from matplotlib.patches import Circle, Rectangle
from torch import Tensor

from groundwork.configs import nonnegative_float, positive_float, positive_int
from groundwork.errors import InvalidInput
from locfacmac.envs.base import VecEnv, action_kind
from locfacmac.envs.drawing import colour, figure_to_array, new_figure

DT = 0.1
DAMPING = 0.25
# Grid offsets (d_row, d_col) of the 8 neighbouring cells, in observation order.
NEIGHBOUR_OFFSETS = ((0, -1), (0, 1), (-1, 0), (1, 0), (-1, -1), (-1, 1), (1, -1), (1, 1))
MOVES = ((0.0, 0.0), (-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0))

# The paper's table for the BCN column: epsilon anneal time, batch size (episodes) and the
# critic/mixer learning rate.
TRAIN_DEFAULTS = {"epsilon_anneal_steps": 100_000, "batch_size": 128, "critic_lr": 0.0005}
# Many cheap updates, as on multi_cartpole: one feed-forward net shared by the robots with
# their ids, 16 updates per iteration on 64 pieces of 10 steps, a faster critic and a
# shorter anneal, and monotonic critic mixers.  Screened on continuous actions (seed 0,
# 40k steps: signed mixers left both learners at random play); then Loc-FACMAC over
# singletons with kappa 0 reached 81% of the reference over 5 continuous seeds and 99% on
# discrete seed 0 within 100k steps, where the paper's settings stayed near random play
# for 120k (BENCHMARKS.md, "Continuous actions" and "Learning").  LOMAQ (singletons,
# kappa 0) reached 99.7% on seed 0 within 100k steps too; QMIX's one mixer only 25%.
TUNED_DEFAULTS = {
    "agent_net": "mlp",
    "share_params": True,
    "agent_id": True,
    "chunk_len": 10,
    "batch_size": 64,
    "updates_per_iteration": 16,
    "critic_lr": 0.003,
    "epsilon_anneal_steps": 30_000,
    "monotonic_mixer": True,
}


@dataclass(frozen=True)
class BCNConfig:
    """Region layout and dynamics.  Defaults: 3 x 3 robots, 50 steps."""

    rows: int = 3
    cols: int = 3
    region_size: float = 1.0
    overlap: float = 0.3
    cover_radius: float = 0.15
    accel: float = 5.0
    max_speed: float = 1.0
    robot_radius: float = 0.05
    collision_penalty: float = 0.0
    episode_limit: int = 50
    actions: str = "discrete"  # or "continuous": a 2-D velocity command

    def validate(self) -> None:
        owner = "bcn"
        action_kind(owner, self.actions)
        positive_int(owner, "rows", self.rows)
        positive_int(owner, "cols", self.cols)
        size = positive_float(owner, "region_size", self.region_size)
        overlap = nonnegative_float(owner, "overlap", self.overlap)
        if overlap >= size:
            raise InvalidInput(f"{owner}: overlap must be smaller than region_size ({size}), got {overlap}")
        positive_float(owner, "cover_radius", self.cover_radius)
        positive_float(owner, "accel", self.accel)
        positive_float(owner, "max_speed", self.max_speed)
        positive_float(owner, "robot_radius", self.robot_radius)
        nonnegative_float(owner, "collision_penalty", self.collision_penalty)
        positive_int(owner, "episode_limit", self.episode_limit)


# Above this many robots the (landmark, robot) and collision terms gather their pairs by
# index instead of one product with a dense [6N, 2P] map, which grows as N^2: at 36
# robots 2x faster, at 100 six times; at 9 the product is a little faster and at 16 they
# are even (BENCHMARKS.md, "Rollout discovery at 100 agents").
GATHER_ABOVE = 16

# Rows of the internal state tensor [6, B, N].
X, Y, VX, VY, LX, LY = range(6)


class BCN(VecEnv):
    """Bounded cooperative navigation over ``num_envs`` copies (see the module docstring).

    Everything an agent observes is a fixed linear function of the state (relative
    positions), so observations are one matrix product ``state @ W + b``; rewards only
    look at the (landmark, robot) pairs whose regions come within ``cover_radius``.
    """

    name = "bcn"
    copy_state = {"_s": 0}
    n_actions = len(MOVES)

    def __init__(self, config: BCNConfig, num_envs: int, seed: int, **kwargs) -> None:
        super().__init__(num_envs, seed, **kwargs)
        self.config = config
        R, C = config.rows, config.cols
        N = self.n_agents = R * C
        self.episode_limit = config.episode_limit
        if config.actions == "continuous":
            self.n_actions, self.action_dim, self.action_bound = 0, 2, config.max_speed
        self.obs_dim = 6 + 5 * len(NEIGHBOUR_OFFSETS)
        self.state_dim = 6 * N
        dev = self.device
        stride = config.region_size - config.overlap
        # the constant maps below are built on the CPU, then moved to the env's device
        agents = torch.arange(N, device="cpu")
        rows, cols = agents // C, agents % C
        self.low = torch.stack([cols * stride, rows * stride], -1).float()  # [N, 2]
        self.high = self.low + config.region_size  # [N, 2]
        self.neighbours = neighbour_table(R, C)  # [N, 8], -1 where the cell is off the grid
        self.obs_weight, self.obs_bias = observation_map(
            self.low, self.neighbours, config.region_size
        )  # [6N, N*obs_dim], [N*obs_dim]
        self.cover_pairs = close_pairs(self.low, self.high, config.cover_radius)  # [P, 2] (l, j)
        touching = close_pairs(self.low, self.high, 2 * config.robot_radius)
        self.collision_pairs = touching[touching[:, 0] != touching[:, 1]]  # ordered (i, j), i != j
        self.gathered = N > GATHER_ABOVE
        maps = ["low", "high", "obs_weight", "obs_bias", "cover_pairs", "collision_pairs"]
        if not self.gathered:
            self.cover_diff = pair_difference_map(self.cover_pairs, N, (LX, LY), (X, Y))  # [6N, 2P]
            self.pair_landmark = one_hot_rows(self.cover_pairs[:, 0], N)  # [P, N]
            self.pair_robot = one_hot_rows(self.cover_pairs[:, 1], N)  # [P, N]
            self.collision_diff = pair_difference_map(self.collision_pairs, N, (X, Y), (X, Y))
            self.collision_robot = one_hot_rows(self.collision_pairs[:, 0], N)
            maps += ["cover_diff", "pair_landmark", "pair_robot", "collision_diff", "collision_robot"]
        for name in maps:
            setattr(self, name, getattr(self, name).to(dev))
        self.low_x, self.low_y = self.low[:, 0], self.low[:, 1]
        self.high_x, self.high_y = self.high[:, 0], self.high[:, 1]
        # [B, 6, N]: x, y, vx, vy, lx, ly; flattened it is the global state and the
        # input of the observation map, so no step copies it into another layout.
        self._s = torch.zeros(num_envs, 6, N, device=dev)

    @property
    def physics_state(self) -> Tensor:
        """``[B, N, 4]``: x, y, vx, vy of every robot (a live view)."""
        return self._s[:, :LX].transpose(1, 2)

    @physics_state.setter
    def physics_state(self, value: Tensor) -> None:
        self._s[:, :LX] = self._checked(value, 4).transpose(1, 2)

    @property
    def landmarks(self) -> Tensor:
        """``[B, N, 2]``: the landmark of each robot's region (a live view)."""
        return self._s[:, LX:].transpose(1, 2)

    @landmarks.setter
    def landmarks(self, value: Tensor) -> None:
        self._s[:, LX:] = self._checked(value, 2).transpose(1, 2)

    def _checked(self, value: Tensor, width: int) -> Tensor:
        value = torch.as_tensor(value, dtype=torch.float32, device=self.device)
        shape = [self.num_envs, self.n_agents, width]
        if list(value.shape) != shape:
            raise InvalidInput(f"bcn: expected a tensor of shape {shape}, got {list(value.shape)}")
        return value

    def _reset_copies(self, mask: Tensor) -> None:
        rows = mask.nonzero().squeeze(1)  # only the copies that restart draw numbers
        u = torch.rand(2, len(rows), 2, self.n_agents, generator=self.generator, device=self.device)
        low, span = self.low.T, (self.high - self.low).T  # [2, N]
        fresh = torch.zeros(len(rows), 6, self.n_agents, device=self.device)
        fresh[:, X:VX] = low + u[0] * span  # robots uniform in their regions
        fresh[:, LX:] = low + u[1] * span  # landmarks uniform in their regions
        self._s[rows] = fresh

    def _advance(self, actions: Tensor, live: Tensor) -> tuple[Tensor, Tensor]:
        cfg = self.config
        x, y, vx, vy, lx, ly = self._s.unbind(1)
        if self.continuous:  # the command is the velocity
            new_vx, new_vy = actions[..., 0], actions[..., 1]
        else:
            push = cfg.accel * DT
            ax = (actions == 2).float() - (actions == 1).float()
            ay = (actions == 4).float() - (actions == 3).float()
            new_vx = vx * (1 - DAMPING) + ax * push
            new_vy = vy * (1 - DAMPING) + ay * push
        speed2 = new_vx * new_vx + new_vy * new_vy
        scale = cfg.max_speed * torch.rsqrt(speed2.clamp_min(cfg.max_speed**2))
        new_vx, new_vy = new_vx * scale, new_vy * scale
        new_x, new_y = x + new_vx * DT, y + new_vy * DT
        inside_x = ((new_x >= self.low_x) & (new_x <= self.high_x)).float()
        inside_y = ((new_y >= self.low_y) & (new_y <= self.high_y)).float()
        new_x = torch.clamp(new_x, self.low_x, self.high_x)
        new_y = torch.clamp(new_y, self.low_y, self.high_y)
        # Blends by multiplying with 0/1 masks: exact, and far cheaper than torch.where here.
        m = live[:, None].float()
        keep = 1 - m
        self._s = torch.stack(
            [
                new_x * m + x * keep,
                new_y * m + y * keep,
                new_vx * inside_x * m + vx * keep,
                new_vy * inside_y * m + vy * keep,
                lx,
                ly,
            ],
            dim=1,
        )
        rewards = self.coverage_rewards() * m
        return rewards, torch.zeros_like(live)

    def _flat_state(self) -> Tensor:
        """The state as ``[B, 6N]``, ordered (quantity, robot): all x, then all y, ..."""
        return self._s.view(self.num_envs, self.state_dim)

    def coverage_rewards(self) -> Tensor:
        """Local rewards ``[B, N]`` of the current positions: covered landmarks split, minus collisions."""
        cfg = self.config
        if self.gathered:
            return self._gathered_rewards()
        flat = self._flat_state()
        covered = self._pair_distance2(flat, self.cover_diff) <= cfg.cover_radius**2  # [B, P]
        covered = covered.float()
        count = covered @ self.pair_landmark  # [B, N] robots covering each landmark
        share = covered / (count @ self.pair_landmark.T).clamp_min(1)  # [B, P]
        rewards = share @ self.pair_robot  # [B, N]
        if cfg.collision_penalty > 0 and len(self.collision_pairs):
            close = self._pair_distance2(flat, self.collision_diff) < (2 * cfg.robot_radius) ** 2
            rewards = rewards - cfg.collision_penalty * (close.float() @ self.collision_robot)
        return rewards

    def _gathered_rewards(self) -> Tensor:
        """:meth:`coverage_rewards` by index over the pairs (teams above ``GATHER_ABOVE``)."""
        cfg = self.config
        landmark, robot = self.cover_pairs.unbind(1)
        covered = (
            self._gathered_distance2(self.cover_pairs, (LX, LY), (X, Y)) <= cfg.cover_radius**2
        ).float()
        count = self._sum_by(landmark, covered)  # [B, N] robots covering each landmark
        rewards = self._sum_by(robot, covered / count.index_select(1, landmark).clamp_min(1))
        if cfg.collision_penalty > 0 and len(self.collision_pairs):
            close = (
                self._gathered_distance2(self.collision_pairs, (X, Y), (X, Y)) < (2 * cfg.robot_radius) ** 2
            )
            rewards = rewards - cfg.collision_penalty * self._sum_by(
                self.collision_pairs[:, 0], close.float()
            )
        return rewards

    def _gathered_distance2(self, pairs: Tensor, first: tuple[int, int], second: tuple[int, int]) -> Tensor:
        """``[B, P]``: squared distance between ``first`` of each pair's a and ``second`` of its b."""
        a, b = pairs.unbind(1)
        d2 = 0.0
        for f, g in zip(first, second):
            d = self._s[:, f].index_select(1, a) - self._s[:, g].index_select(1, b)
            d2 = d2 + d * d
        return d2

    def _sum_by(self, index: Tensor, values: Tensor) -> Tensor:
        """``[B, N]``: ``values [B, P]`` summed into the robots ``index [P]`` names."""
        return torch.zeros(values.shape[0], self.n_agents, device=values.device).index_add_(1, index, values)

    @staticmethod
    def _pair_distance2(flat: Tensor, diff_map: Tensor) -> Tensor:
        diff = flat @ diff_map  # [B, 2P]: all x differences, then all y differences
        dx, dy = diff.chunk(2, dim=1)
        return dx * dx + dy * dy

    def observe(self) -> Tensor:
        obs = torch.addmm(self.obs_bias, self._flat_state(), self.obs_weight)
        return obs.view(self.num_envs, self.n_agents, self.obs_dim)

    def _state_from(self, obs: Tensor) -> Tensor:
        return self._flat_state()

    def true_graph(self) -> nx.Graph:
        """Robots whose regions overlap in a set of positive area."""
        lo, hi = self.low.cpu(), self.high.cpu()
        overlap = (torch.minimum(hi[:, None], hi[None]) - torch.maximum(lo[:, None], lo[None])).amin(-1)
        graph = nx.Graph()
        graph.add_nodes_from(range(self.n_agents))
        i, j = torch.nonzero(torch.triu(overlap > 1e-9, diagonal=1), as_tuple=True)
        graph.add_edges_from(zip(i.tolist(), j.tolist()))
        return graph

    def render_frame(self, index: int = 0) -> np.ndarray:
        cfg = self.config
        width = float(self.high[:, 0].max())
        height = float(self.high[:, 1].max())
        fig = new_figure(4.5 * width / max(width, height) + 0.4, 4.5 * height / max(width, height) + 0.6)
        ax = fig.add_axes((0.03, 0.03, 0.94, 0.86))
        pos = self.physics_state[index, :, :2]
        marks = self.landmarks[index]
        covered = (torch.cdist(marks, pos) <= cfg.cover_radius).any(-1).tolist()
        pos, marks = pos.tolist(), marks.tolist()
        for i in range(self.n_agents):
            lo = self.low[i].tolist()
            ax.add_patch(
                Rectangle(
                    lo,
                    cfg.region_size,
                    cfg.region_size,
                    facecolor=colour(i),
                    alpha=0.10,
                    edgecolor=colour(i),
                    linewidth=1,
                )
            )
        for i in range(self.n_agents):
            ax.add_patch(
                Circle(
                    marks[i],
                    cfg.cover_radius,
                    facecolor="none",
                    edgecolor="#444444",
                    linestyle="--" if not covered[i] else "-",
                    linewidth=1,
                )
            )
            ax.scatter(*marks[i], marker="x", color="#2ca02c" if covered[i] else "#444444", s=30)
            ax.scatter(*pos[i], color=colour(i), s=70, edgecolor="black", linewidth=0.5, zorder=3)
        ax.set_xlim(-0.05, width + 0.05)
        ax.set_ylim(-0.05, height + 0.05)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(
            f"bcn  t={int(self.t[index])}  landmarks covered {sum(covered)}/{self.n_agents}",
            fontsize=9,
        )
        return figure_to_array(fig)


def neighbour_table(rows: int, cols: int) -> Tensor:
    """``[N, 8]`` index of the robot in each neighbouring cell (``NEIGHBOUR_OFFSETS``), -1 if none."""
    table = torch.full((rows * cols, len(NEIGHBOUR_OFFSETS)), -1, dtype=torch.long, device="cpu")
    for i in range(rows * cols):
        r, c = divmod(i, cols)
        for k, (dr, dc) in enumerate(NEIGHBOUR_OFFSETS):
            if 0 <= r + dr < rows and 0 <= c + dc < cols:
                table[i, k] = (r + dr) * cols + (c + dc)
    return table


def observation_map(low: Tensor, neighbours: Tensor, size: float) -> tuple[Tensor, Tensor]:
    """``W [6N, N*obs_dim]`` and ``b`` with ``obs = flat_state @ W + b`` (layout in the module docstring)."""
    N, K = neighbours.shape
    D = 6 + 5 * K
    W = torch.zeros(6 * N, N * D, device="cpu")
    b = torch.zeros(N * D, device="cpu")
    half = size / 2

    def col(i: int, k: int) -> int:
        return i * D + k

    def row(quantity: int, robot: int) -> int:
        return quantity * N + robot

    for i in range(N):
        for axis, (pos, vel, mark) in enumerate(((X, VX, LX), (Y, VY, LY))):
            W[row(pos, i), col(i, axis)] = 1 / half  # own position about the region centre
            b[col(i, axis)] = -(float(low[i, axis]) + half) / half
            W[row(vel, i), col(i, 2 + axis)] = 1.0
            W[row(mark, i), col(i, 4 + axis)] += 1 / size  # own landmark, relative
            W[row(pos, i), col(i, 4 + axis)] -= 1 / size
            for k in range(K):
                j = int(neighbours[i, k])
                if j < 0:
                    continue
                base = 6 + 5 * k
                W[row(pos, j), col(i, base + axis)] += 1 / size  # neighbour robot, relative
                W[row(pos, i), col(i, base + axis)] -= 1 / size
                W[row(mark, j), col(i, base + 2 + axis)] += 1 / size  # neighbour landmark
                W[row(pos, i), col(i, base + 2 + axis)] -= 1 / size
                b[col(i, base + 4)] = 1.0  # "cell exists"
    return W, b


def close_pairs(low: Tensor, high: Tensor, radius: float) -> Tensor:
    """Ordered pairs ``(a, b)`` [P, 2] whose regions come within ``radius`` of each other."""
    gap = torch.maximum(low[:, None], low[None]) - torch.minimum(high[:, None], high[None])
    distance = gap.clamp_min(0).norm(dim=-1)  # [N, N] box-to-box distance
    return torch.nonzero(distance <= radius)


def pair_difference_map(pairs: Tensor, n: int, first: tuple[int, int], second: tuple[int, int]) -> Tensor:
    """``[6N, 2P]`` so that ``flat_state @ map`` gives, for pair ``(a, b)``, ``first(a) - second(b)``
    along x (first P columns) and y (last P columns); ``first``/``second`` name state rows."""
    P = len(pairs)
    M = torch.zeros(6 * n, 2 * P, device="cpu")
    for p, (a, b) in enumerate(pairs.tolist()):
        for axis in range(2):
            M[first[axis] * n + a, axis * P + p] += 1.0
            M[second[axis] * n + b, axis * P + p] -= 1.0
    return M


def one_hot_rows(index: Tensor, n: int) -> Tensor:
    """``[len(index), n]`` float matrix with a 1 at ``index[p]`` in row p."""
    return torch.nn.functional.one_hot(index, n).float()


def reference_policy(env: BCN, braking: float = 0.1) -> Callable[[Tensor], Tensor]:
    """Each robot takes the push whose predicted position ``braking`` seconds after the next
    step is nearest its own landmark (every landmark lies in its robot's region, so all of
    them can be covered at once).  Over 512 episodes (seed 0) braking 0 and 0.1 score alike
    (414.5), 0.3 406.7, 0.5 334.8.  With continuous actions it commands the velocity that
    reaches the landmark in one step, which the env scales down to the maximum speed."""
    cfg = env.config
    moves = torch.tensor(MOVES, device=env.device)  # [5, 2]
    push = cfg.accel * DT

    def act(obs: Tensor) -> Tensor:
        robots = env.physics_state  # [B, N, 4]: x, y, vx, vy
        pos, vel, mark = robots[..., :2], robots[..., 2:], env.landmarks  # [B, N, 2]
        if env.continuous:  # straight at the landmark, arriving within the step where it can
            v = (mark - pos) / DT
            return v * (cfg.max_speed / v.norm(dim=-1, keepdim=True).clamp_min(1e-9)).clamp(max=1.0)
        v = vel[:, :, None] * (1 - DAMPING) + moves * push  # [B, N, 5, 2]: each push's next velocity
        speed = v.norm(dim=-1, keepdim=True).clamp_min(1e-9)
        v = v * (cfg.max_speed / speed).clamp(max=1.0)
        ahead = pos[:, :, None] + v * (DT + braking)
        return ((ahead - mark[:, :, None]) ** 2).sum(-1).argmin(-1)  # [B, N]

    return act
