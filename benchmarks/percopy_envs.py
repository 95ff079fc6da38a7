"""Plain per-copy Python implementations of the three environments' dynamics.

This is how most MARL codebases write an environment: one object per copy, Python
loops over agents, and a list of copies stepped one after another.  They implement
exactly the rules of :mod:`locfacmac.envs` and serve twice: as the baseline of
``benchmarks/env_throughput.py`` and as the plain-loop oracle the tests check the
vectorised environments against.
"""

from __future__ import annotations

import math
import random

from locfacmac.envs.bcn import DAMPING, MOVES, NEIGHBOUR_OFFSETS
from locfacmac.envs.bcn import DT as BCN_DT
from locfacmac.envs.multi_cartpole import (
    DT,
    FORCE,
    GRAVITY,
    HALF_LENGTH,
    INIT_NOISE,
    POLE_MASS,
    POLE_MASS_LENGTH,
    THETA_LIMIT,
    TOTAL_MASS,
)


class HallwayCopy:
    def __init__(self, groups, chain, episode_limit, seed=0):
        self.groups = [list(g) for g in groups]
        self.chain = list(chain)
        self.limit = episode_limit
        self.rng = random.Random(seed)
        self.reset()

    def reset(self):
        self.pos = [self.rng.randint(1, length) for length in self.chain]
        self.status = ["active"] * len(self.groups)
        self.t = 0

    def step(self, actions):
        old = list(self.pos)
        new = list(self.pos)
        for g, members in enumerate(self.groups):
            if self.status[g] != "active":
                continue
            for i in members:
                if actions[i] == 1:
                    new[i] = max(0, new[i] - 1)
                elif actions[i] == 2:
                    new[i] = min(self.chain[i], new[i] + 1)
        complete = []
        for g, members in enumerate(self.groups):
            if self.status[g] != "active":
                continue
            at_goal = [new[i] == 0 for i in members]
            if all(at_goal):
                complete.append(g)
            elif any(at_goal):
                self.status[g] = "failed"
        rewards = [0.0] * len(self.pos)
        if len(complete) >= 2:
            for g in complete:
                for i in self.groups[g]:
                    new[i] = old[i]
        else:
            for g in complete:
                self.status[g] = "scored"
                for i in self.groups[g]:
                    rewards[i] = 1.0 / len(self.groups[g])
        self.pos = new
        self.t += 1
        terminated = all(s != "active" for s in self.status)
        truncated = self.t >= self.limit and not terminated
        return rewards, terminated, truncated

    def observe(self):
        width = max(self.chain) + 1
        obs = []
        for g, members in enumerate(self.groups):
            for i in members:
                row = [0.0] * (width + 1)
                row[self.pos[i]] = 1.0
                row[-1] = 1.0 if self.status[g] == "active" else 0.0
                obs.append((i, row))
        return [row for _, row in sorted(obs)]


class MultiCartPoleCopy:
    def __init__(self, n_agents, spring_k, spacing, episode_limit, seed=0):
        self.n, self.k, self.spacing, self.limit = n_agents, spring_k, spacing, episode_limit
        self.rng = random.Random(seed)
        self.reset()

    def reset(self):
        u = self.rng.uniform
        self.state = [
            [i * self.spacing + u(-INIT_NOISE, INIT_NOISE)] + [u(-INIT_NOISE, INIT_NOISE) for _ in range(3)]
            for i in range(self.n)
        ]
        self.alive = [True] * self.n
        self.t = 0

    def step(self, actions):
        n, sp, k = self.n, self.spacing, self.k
        xs = [s[0] for s in self.state]  # every spring sees the positions before the step
        new_state = [list(s) for s in self.state]
        for i in range(n):
            if not self.alive[i]:
                continue
            x, x_dot, theta, theta_dot = self.state[i]
            left = xs[i - 1] if i > 0 else -sp
            right = xs[i + 1] if i < n - 1 else n * sp
            spring = k * (right - x - sp) - k * (x - left - sp)
            force = (FORCE if actions[i] == 1 else -FORCE) + spring
            cos, sin = math.cos(theta), math.sin(theta)
            temp = (force + POLE_MASS_LENGTH * theta_dot**2 * sin) / TOTAL_MASS
            theta_acc = (GRAVITY * sin - cos * temp) / (
                HALF_LENGTH * (4.0 / 3.0 - POLE_MASS * cos**2 / TOTAL_MASS)
            )
            x_acc = temp - POLE_MASS_LENGTH * theta_acc * cos / TOTAL_MASS
            s = [x + DT * x_dot, x_dot + DT * x_acc, theta + DT * theta_dot, theta_dot + DT * theta_acc]
            if abs(s[2]) > THETA_LIMIT or s[0] <= -sp or s[0] >= n * sp:
                self.alive[i] = False
                s[1] = s[3] = 0.0
            new_state[i] = s
        self.state = new_state
        self.t += 1
        rewards = [1.0 if a else 0.0 for a in self.alive]
        terminated = not any(self.alive)
        truncated = self.t >= self.limit and not terminated
        return rewards, terminated, truncated

    def observe(self):
        return [
            [s[0] - i * self.spacing, s[1], s[2], s[3], 1.0 if self.alive[i] else 0.0]
            for i, s in enumerate(self.state)
        ]


class BCNCopy:
    def __init__(
        self, rows, cols, region_size, overlap, cover_radius, accel, max_speed, episode_limit, seed=0
    ):
        self.n, self.rows, self.cols = rows * cols, rows, cols
        stride = region_size - overlap
        self.low = [((i % cols) * stride, (i // cols) * stride) for i in range(self.n)]
        self.size, self.radius = region_size, cover_radius
        self.accel, self.max_speed, self.limit = accel, max_speed, episode_limit
        self.rng = random.Random(seed)
        self.reset()

    def _inside(self, i):
        lx, ly = self.low[i]
        return [lx + self.rng.random() * self.size, ly + self.rng.random() * self.size]

    def reset(self):
        self.state = [self._inside(i) + [0.0, 0.0] for i in range(self.n)]
        self.landmarks = [self._inside(i) for i in range(self.n)]
        self.t = 0

    def step(self, actions):
        for i in range(self.n):
            x, y, vx, vy = self.state[i]
            mx, my = MOVES[actions[i]]
            vx = vx * (1 - DAMPING) + mx * self.accel * BCN_DT
            vy = vy * (1 - DAMPING) + my * self.accel * BCN_DT
            speed = math.hypot(vx, vy)
            if speed > self.max_speed:
                vx, vy = vx * self.max_speed / speed, vy * self.max_speed / speed
            x, y = x + vx * BCN_DT, y + vy * BCN_DT
            lx, ly = self.low[i]
            if not lx <= x <= lx + self.size:
                x, vx = min(max(x, lx), lx + self.size), 0.0
            if not ly <= y <= ly + self.size:
                y, vy = min(max(y, ly), ly + self.size), 0.0
            self.state[i] = [x, y, vx, vy]
        rewards = [0.0] * self.n
        for lx, ly in self.landmarks:
            covering = [
                j
                for j in range(self.n)
                if math.hypot(self.state[j][0] - lx, self.state[j][1] - ly) <= self.radius
            ]
            for j in covering:
                rewards[j] += 1.0 / len(covering)
        self.t += 1
        return rewards, False, self.t >= self.limit

    def observe(self):
        obs = []
        for i in range(self.n):
            x, y, vx, vy = self.state[i]
            lx, ly = self.low[i]
            half = self.size / 2
            mx, my = self.landmarks[i]
            row = [
                (x - lx - half) / half,
                (y - ly - half) / half,
                vx,
                vy,
                (mx - x) / self.size,
                (my - y) / self.size,
            ]
            r, c = divmod(i, self.cols)
            for dr, dc in NEIGHBOUR_OFFSETS:
                if 0 <= r + dr < self.rows and 0 <= c + dc < self.cols:
                    j = (r + dr) * self.cols + c + dc
                    ox, oy = self.state[j][0], self.state[j][1]
                    nx_, ny_ = self.landmarks[j]
                    row += [
                        (ox - x) / self.size,
                        (oy - y) / self.size,
                        (nx_ - x) / self.size,
                        (ny_ - y) / self.size,
                        1.0,
                    ]
                else:
                    row += [0.0] * 5
            obs.append(row)
        return obs
