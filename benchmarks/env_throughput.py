"""Env-steps per second of the vectorised environments against a per-copy Python loop.

For each environment and each number of copies B, both implementations are timed side
by side in this one run, on one thread: the vectorised ``make_env(...).step`` (with
observations, state and autoreset) and a list of B plain Python copies
(``benchmarks/percopy_envs.py``) stepped one after another, each returning its
observations and resetting when its episode ends.  An env-step is one step of one
copy (all of its agents).  Each figure is the median of ``--repeats`` timed blocks.

    python -m benchmarks.env_throughput [--sizes 1 256 4096] [--repeats 5]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import torch

from benchmarks.percopy_envs import BCNCopy, HallwayCopy, MultiCartPoleCopy
from locfacmac.envs import make_env

GOAL_STEPS_PER_S = {"hallway": 2_000_000, "multi_cartpole": 2_000_000}
GOAL_RATIO = 20.0


def per_copy_envs(env, count: int) -> list:
    cfg = env.config
    if env.name == "hallway":
        return [
            HallwayCopy(env.reward_groups, cfg.chain_lengths, cfg.episode_limit, seed=i) for i in range(count)
        ]
    if env.name == "multi_cartpole":
        return [
            MultiCartPoleCopy(cfg.n_agents, cfg.spring_k, cfg.spacing, cfg.episode_limit, seed=i)
            for i in range(count)
        ]
    return [
        BCNCopy(
            cfg.rows,
            cfg.cols,
            cfg.region_size,
            cfg.overlap,
            cfg.cover_radius,
            cfg.accel,
            cfg.max_speed,
            cfg.episode_limit,
            seed=i,
        )
        for i in range(count)
    ]


def median_rate(run_block, steps_per_block: int, copies: int, repeats: int) -> float:
    run_block()  # warm-up
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        run_block()
        rates.append(steps_per_block * copies / (time.perf_counter() - start))
    return statistics.median(rates)


def vectorised_rate(name: str, copies: int, repeats: int, budget_s: float) -> float:
    env = make_env(name, num_envs=copies, seed=0)
    env.reset()
    gen = torch.Generator().manual_seed(1)
    actions = [env.random_actions(gen) for _ in range(32)]
    steps = calibrate(lambda k: [env.step(actions[i % 32]) for i in range(k)], budget_s)

    def block() -> None:
        for i in range(steps):
            env.step(actions[i % 32])

    return median_rate(block, steps, copies, repeats)


def per_copy_rate(name: str, copies: int, repeats: int, budget_s: float) -> float:
    env = make_env(name, num_envs=copies, seed=0)
    copies_list = per_copy_envs(env, copies)
    gen = torch.Generator().manual_seed(1)
    actions = [env.random_actions(gen).tolist() for _ in range(8)]

    def run(k: int) -> None:
        for i in range(k):
            batch = actions[i % 8]
            for copy, act in zip(copies_list, batch):
                _, terminated, truncated = copy.step(act)
                if terminated or truncated:
                    copy.reset()
                copy.observe()

    steps = calibrate(run, budget_s)
    return median_rate(lambda: run(steps), steps, copies, repeats)


def calibrate(run, budget_s: float) -> int:
    """Steps per timed block so that one block takes about ``budget_s``."""
    start = time.perf_counter()
    run(1)
    once = max(time.perf_counter() - start, 1e-6)
    return max(1, min(2000, int(budget_s / once)))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 256, 4096])
    parser.add_argument("--envs", nargs="+", default=["hallway", "multi_cartpole", "bcn"])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--block-seconds", type=float, default=0.4)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(
        f"torch {torch.__version__}, 1 thread, {platform.processor() or platform.machine()}, "
        f"median of {args.repeats} blocks"
    )
    print(f"{'env':<15}{'B':>6}{'vectorised/s':>16}{'per-copy/s':>14}{'ratio':>9}")
    verdicts = []
    for name in args.envs:
        for copies in args.sizes:
            fast = vectorised_rate(name, copies, args.repeats, args.block_seconds)
            slow = per_copy_rate(name, copies, args.repeats, args.block_seconds)
            print(f"{name:<15}{copies:>6}{fast:>16,.0f}{slow:>14,.0f}{fast / slow:>8.1f}x", flush=True)
            if copies == 4096:
                goal = GOAL_STEPS_PER_S.get(name)
                ok = (goal is None or fast >= goal) and fast / slow >= GOAL_RATIO
                target = f">= {goal:,} steps/s and " if goal else ""
                verdicts.append(
                    f"{name} at B=4096: {target}>= {GOAL_RATIO:.0f}x -> {'met' if ok else 'MISSED'}"
                )
    for line in verdicts:
        print(line)


if __name__ == "__main__":
    main()
