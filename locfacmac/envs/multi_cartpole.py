"""Coupled multi-cart-pole (paper Section V-A-2, after LOMAQ), vectorised over copies.

``N`` carts share one track.  ``x`` is the absolute track position: cart i rests at
``i * spacing``; neighbouring carts are joined by springs of stiffness ``spring_k`` and
rest length ``spacing``, and the end carts are tied by the same springs to walls at
``-spacing`` and ``N * spacing``.  Each cart carries a classic cart-pole (gravity 9.8,
cart mass 1.0, pole mass 0.1, half-length 0.5, push of +-10 N, dt 0.02, explicit
Euler as in Gymnasium's CartPole).  Action 0 pushes left, 1 pushes right.

All carts move at once: every spring force comes from the positions before the step
(LOMAQ's code steps carts left to right, so a cart's left spring sees its neighbour's
new position; that asymmetry is deliberately not copied).

A cart fails when its pole leans beyond 12 degrees or it leaves the open interval
``(-spacing, N * spacing)``.  A failed cart stops where it is (velocities zeroed) and
stays there as a fixed anchor for its neighbours' springs.  Each cart earns +1 for
every step after which its pole is still up.  The episode terminates when every cart
has failed and is truncated at ``episode_limit``.

Observation of cart i: displacement from its rest position, cart velocity, pole angle,
pole angular velocity, and a 0/1 "pole up" flag; the global state is all of them.

With ``actions="continuous"`` each cart takes one number in [-1, 1], the force as a
fraction of the push (+1 is 10 N to the right); values outside are clipped.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import networkx as nx
import numpy as np
import scipy.linalg
import torch
from matplotlib.patches import Rectangle
from torch import Tensor

from groundwork.configs import nonnegative_float, positive_float, positive_int
from groundwork.errors import InvalidInput
from locfacmac.envs.base import VecEnv, action_kind
from locfacmac.envs.drawing import colour, figure_to_array, new_figure

GRAVITY = 9.8
CART_MASS = 1.0
POLE_MASS = 0.1
TOTAL_MASS = CART_MASS + POLE_MASS
HALF_LENGTH = 0.5
POLE_MASS_LENGTH = POLE_MASS * HALF_LENGTH
FORCE = 10.0
DT = 0.02
THETA_LIMIT = 12 * 2 * math.pi / 360
INIT_NOISE = 0.05

# The paper's table for the Multi-Cartpole column: epsilon anneal time, batch size
# (episodes) and the critic/mixer learning rate.
TRAIN_DEFAULTS = {"epsilon_anneal_steps": 20_000, "batch_size": 128, "critic_lr": 0.008}
# The tuned profile here (BENCHMARKS.md, "Learning"): many cheap updates rather than few
# costly ones, which cut the wall time to half the reference's return 10.5-fold: one
# feed-forward net shared by the carts with their ids, updates on pieces of 16 steps
# instead of 1 on 128 whole 300-step episodes.  32 updates on 64 pieces per iteration of 8
# episodes rather than 4 on 256: on 6 carts (seed 0, 500k steps) the best greedy test rose
# from 85% of the reference to 99-100%, discrete and continuous alike (both still swing
# between tests), and the continuous learner's 100k-step screen from 576 to 945
# (BENCHMARKS.md, "Continuous actions").  No time inputs and monotonic critic mixers, as
# measured: balancing needs no clock, and a one-hot of 301 steps in the mixers' state
# would multiply their hypernetworks' cost.
TUNED_DEFAULTS = {
    "agent_net": "mlp",
    "share_params": True,
    "agent_id": True,
    "chunk_len": 16,
    "batch_size": 64,
    "updates_per_iteration": 32,
    "time_input": "none",
    "monotonic_mixer": True,
}
# Discovery: a push reaches a neighbour's return only through the spring.  By simulation
# (uniformly random play from replay states, gamma 0.99) it moves a neighbour's value by a
# Var over a_j of 0.04-0.07, a cart two away by 0.0016-0.003; under the old settings the
# critics' a_j spread was the same with the springs removed (spring_k 0) as with them, so
# it was all estimation noise.  Valuing uniform play on uniform data (a_j varied in every
# state), without the last action in the inputs, with five times the critic updates and a
# faster target, puts the weakest neighbour pair 3.8-4.9 times above the strongest other
# pair (4 carts, 60000 steps, seeds 0-2).  Fresh play rather than replay: the pair critics
# learn a real j's fixed pairing with i by heart where the placebos' ghosts, drawn afresh in
# each batch, cannot be (4 carts without springs: null pairs 2.22x their placebos at 40k
# steps and 4 updates per batch); the same updates on four times the play (160k steps, 1 per
# batch) bring the null to 1.03-1.33x and keep the line's neighbours 8-11x theirs
# (BENCHMARKS.md, "The critic modes' floor").
DISCOVER_DEFAULTS = {
    "steps": 160_000,
    "updates_per_iteration": 1,
    "pair_policy": "uniform",
    "epsilon_finish": 1.0,
    "pair_last_action": False,
    "pair_updates": 5,
    "pair_lr": 0.001,
    "pair_target_rate": 0.05,
    "xi_checkpoints": 4,
    # rollout mode: a push reaches a neighbour's return only after a few steps (none within
    # 3, by rollouts), and over 20 steps it reaches carts two away as well (6 carts, seed 0:
    # f1 0.714 at 20, 1.0 at 10)
    "rollout_horizon": 10,
}


@dataclass(frozen=True)
class MultiCartPoleConfig:
    """Coupled cart-poles.  Defaults: 6 carts, k = 10, spacing 1.0, 300 steps."""

    n_agents: int = 6
    spring_k: float = 10.0
    spacing: float = 1.0
    episode_limit: int = 300
    actions: str = "discrete"  # or "continuous": a force in [-1, 1] times the push

    def validate(self) -> None:
        owner = "multi_cartpole"
        action_kind(owner, self.actions)
        positive_int(owner, "n_agents", self.n_agents)
        nonnegative_float(owner, "spring_k", self.spring_k)
        positive_float(owner, "spacing", self.spacing)
        positive_int(owner, "episode_limit", self.episode_limit)


def cartpole_accelerations(force: Tensor, theta: Tensor, theta_dot: Tensor) -> tuple[Tensor, Tensor]:
    """Cart and pole accelerations of the classic cart-pole under a horizontal ``force``.

    The equations of Barto, Sutton and Anderson (1983) as Gymnasium's CartPole writes them.
    """
    cos, sin = torch.cos(theta), torch.sin(theta)
    temp = (force + POLE_MASS_LENGTH * theta_dot**2 * sin) / TOTAL_MASS
    theta_acc = (GRAVITY * sin - cos * temp) / (HALF_LENGTH * (4.0 / 3.0 - POLE_MASS * cos**2 / TOTAL_MASS))
    x_acc = temp - POLE_MASS_LENGTH * theta_acc * cos / TOTAL_MASS
    return x_acc, theta_acc


def spring_laplacian(n: int) -> Tensor:
    """Laplacian ``[n, n]`` of the spring chain wall-0-1-...-(n-1)-wall (walls are not nodes)."""
    ones = torch.ones(n - 1, device="cpu")
    lap = 2 * torch.eye(n, device="cpu") - torch.diag(ones, 1) - torch.diag(ones, -1)
    return lap


class MultiCartPole(VecEnv):
    """Coupled cart-poles over ``num_envs`` copies (see the module docstring)."""

    name = "multi_cartpole"
    copy_state = {"_s": 1, "alive": 0}
    n_actions = 2

    def __init__(self, config: MultiCartPoleConfig, num_envs: int, seed: int, **kwargs) -> None:
        super().__init__(num_envs, seed, **kwargs)
        self.config = config
        N = self.n_agents = config.n_agents
        self.episode_limit = config.episode_limit
        if config.actions == "continuous":
            self.n_actions, self.action_dim, self.action_bound = 0, 1, 1.0
        self.obs_dim = 5
        self.state_dim = N * self.obs_dim
        dev = self.device
        self.spacing = config.spacing
        self.rest = torch.arange(N, device=dev, dtype=torch.float32) * config.spacing  # [N]
        self.stiffness = config.spring_k * spring_laplacian(N).to(dev)  # [N, N]
        self._s = torch.zeros(4, num_envs, N, device=dev)  # [4, B, N]: x, x_dot, theta, theta_dot
        self.alive = torch.ones(num_envs, N, dtype=torch.bool, device=dev)  # [B, N]

    @property
    def physics_state(self) -> Tensor:
        """``[B, N, 4]``: x (absolute track position), x_dot, theta, theta_dot.

        A live view: writing into it changes the environment.
        """
        return self._s.permute(1, 2, 0)

    @physics_state.setter
    def physics_state(self, value: Tensor) -> None:
        value = torch.as_tensor(value, dtype=torch.float32, device=self.device)
        if tuple(value.shape) != (self.num_envs, self.n_agents, 4):
            raise InvalidInput(
                f"multi_cartpole: physics_state must have shape {[self.num_envs, self.n_agents, 4]}"
            )
        self._s = value.permute(2, 0, 1).contiguous()

    def spring_forces(self, x: Tensor) -> Tensor:
        """Net spring force on every cart ``[B, N]`` from positions ``x`` ``[B, N]``.

        Hooke's law for the chain wall-cart-...-cart-wall with rest length ``spacing``:
        ``F = -k L (x - rest)`` with ``L`` the chain's Laplacian (the walls sit at their
        carts' rest offsets, so they add no constant term).
        """
        return -(x - self.rest) @ self.stiffness

    def _reset_copies(self, mask: Tensor) -> None:
        rows = mask.nonzero().squeeze(1)  # only the copies that restart draw numbers
        noise = torch.rand(4, len(rows), self.n_agents, generator=self.generator, device=self.device)
        fresh = (2 * noise - 1) * INIT_NOISE  # [4, R, N] uniform in +-0.05
        fresh[0] += self.rest
        self._s[:, rows] = fresh
        self.alive[rows] = True

    def _advance(self, actions: Tensor, live: Tensor) -> tuple[Tensor, Tensor]:
        x, x_dot, theta, theta_dot = self._s
        push = (actions[..., 0] if self.continuous else (2 * actions - 1).float()) * FORCE  # [B, N]
        x_acc, theta_acc = cartpole_accelerations(push + self.spring_forces(x), theta, theta_dot)
        new_x, new_theta = x + DT * x_dot, theta + DT * theta_dot
        off_track = (new_x <= -self.spacing) | (new_x >= self.n_agents * self.spacing)
        moving = self.alive & live[:, None]  # [B, N]
        failed = moving & ((new_theta.abs() > THETA_LIMIT) | off_track)
        # Blends by multiplying with 0/1 masks: exact, and far cheaper than torch.where here.
        m, keep = moving.float(), (~moving).float()
        spin = (moving & ~failed).float()  # a failing cart stops: its velocities become 0
        self._s = torch.stack(
            [
                new_x * m + x * keep,
                (x_dot + DT * x_acc) * spin + x_dot * keep,
                new_theta * m + theta * keep,
                (theta_dot + DT * theta_acc) * spin + theta_dot * keep,
            ]
        )
        self.alive = self.alive & ~failed
        rewards = (self.alive & live[:, None]).float()  # [B, N]
        terminated = ~self.alive.any(-1)
        return rewards, terminated

    def observe(self) -> Tensor:
        obs = torch.empty(self.num_envs, self.n_agents, self.obs_dim, device=self.device)
        obs[..., 0] = self._s[0] - self.rest
        obs[..., 1:4] = self._s[1:].permute(1, 2, 0)
        obs[..., 4] = self.alive
        return obs  # [B, N, 5]

    def _state_from(self, obs: Tensor) -> Tensor:
        return obs.reshape(self.num_envs, self.state_dim)

    def true_graph(self) -> nx.Graph:
        """The line of springs; without springs (``spring_k`` 0) no cart affects another."""
        return nx.path_graph(self.n_agents) if self.config.spring_k > 0 else nx.empty_graph(self.n_agents)

    def render_frame(self, index: int = 0) -> np.ndarray:
        N, sp = self.n_agents, self.spacing
        fig = new_figure(max(5.0, 1.1 * (N + 1)), 2.6)
        ax = fig.add_axes((0.02, 0.05, 0.96, 0.82))
        x, _, theta, _ = self._s[:, index]
        alive = self.alive[index].tolist()
        ax.plot([-sp, N * sp], [0, 0], color="#444444", linewidth=1.5)
        for wall in (-sp, N * sp):
            ax.plot([wall, wall], [-0.05, 0.6], color="#444444", linewidth=4)
        anchors = [-sp, *x.tolist(), N * sp]
        for a, b in zip(anchors[:-1], anchors[1:]):
            zig = np.linspace(a, b, 17)
            ax.plot(zig, 0.08 + 0.03 * (np.arange(17) % 2), color="#999999", linewidth=1)
        cart_w = 0.3 * sp
        for i in range(N):
            xi, ti = float(x[i]), float(theta[i])
            c = colour(i) if alive[i] else "#bbbbbb"
            ax.add_patch(Rectangle((xi - cart_w / 2, 0.0), cart_w, 0.16, color=c))
            tip = (xi + 2 * HALF_LENGTH * math.sin(ti) * 0.6, 0.16 + 2 * HALF_LENGTH * math.cos(ti) * 0.6)
            ax.plot([xi, tip[0]], [0.16, tip[1]], color="#8c564b" if alive[i] else "#d62728", linewidth=3)
        ax.set_xlim(-sp * 1.1, N * sp * 1.02 + 0.1)
        ax.set_ylim(-0.1, 0.9)
        ax.set_aspect("equal")
        ax.axis("off")
        ax.set_title(f"multi_cartpole  t={int(self.t[index])}  poles up {sum(alive)}/{N}", fontsize=9)
        return figure_to_array(fig)


def cartpole_gain(spring_k: float) -> np.ndarray:
    """The LQR gain ``K [4]`` (force = -K s) of one cart-pole held by two springs of stiffness
    ``spring_k``, linearised about upright, in the env's discrete time (Euler, dt 0.02)."""
    m, M, l, g = POLE_MASS, CART_MASS, HALF_LENGTH, GRAVITY
    total = m + M
    # Gymnasium's cart-pole equations linearised at theta = 0: theta_acc = a * theta + b * F,
    # x_acc = (F - m l theta_acc) / total, with F the push plus the spring force -2k x.
    denom = l * (4.0 / 3.0 - m / total)
    a, b = g / denom, -1.0 / (total * denom)
    c = 1.0 / total
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    A[1, 2] = -m * l * a * c  # x_acc from theta
    A[3, 2] = a
    B = np.array([[0.0], [c - m * l * b * c], [0.0], [b]])
    spring = -2 * spring_k  # the two springs at rest length, as a force per unit displacement
    A[1, 0] += spring * (c - m * l * b * c)
    A[3, 0] += spring * b
    dt = DT
    Ad, Bd = np.eye(4) + dt * A, dt * B
    Q, R = np.diag([1.0, 1.0, 10.0, 1.0]), np.array([[0.01]])
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    return (np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)).ravel()


def reference_policy(env: MultiCartPole) -> Callable[[Tensor], Tensor]:
    """Each cart pushes with the sign of the LQR force of its own observation, the springs of
    its neighbours being its disturbance (it balances every pole for all 300 steps).  With
    continuous actions it applies the LQR force itself, clipped to the push."""
    gain = torch.tensor(cartpole_gain(env.config.spring_k), dtype=torch.float32, device=env.device)

    def act(obs: Tensor) -> Tensor:
        force = -(obs[..., :4] @ gain)  # [B, N]: displacement, x_dot, theta, theta_dot
        if env.continuous:
            return (force / FORCE).clamp(-1.0, 1.0)[..., None]  # [B, N, 1]
        return (force > 0).long()  # 1 pushes right

    return act
