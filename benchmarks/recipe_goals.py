"""The default recipe on the built-in envs: the learning issue's goals, with no per-env
learning settings (``locfac train`` with only the task, the partition, steps and seed).

    python -m benchmarks.recipe_goals --goals hallway22 carts6 bcn33 hallway12 --seeds 0 1 2 3 4

Runs go ``--parallel`` (2) at a time, one thread each.  For each run it prints the env
steps and the run's own wall time to the first greedy test (32 episodes) at the goal,
the best and the last test, and the absolute return: ``best.pt`` re-evaluated on 320
greedy episodes (seed 3) after the run.  A goal holds on a seed when a test reached it
within the goal's steps.  ``--locfac-arg`` appends to every ``locfac train`` (a screen of
one setting: ``--locfac-arg=--set --locfac-arg=target_update_rate=0.05``).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from benchmarks.run_queue import Job, run_queue
from groundwork.tables import read_rows
from locfacmac.evaluation import evaluate


@dataclass(frozen=True)
class Goal:
    args: tuple[str, ...]  # the task for `locfac train`
    steps: int
    target: float  # a test return, or with share a share of the reference
    share: bool
    log_interval: int

    def reached(self, row: dict) -> bool:
        value = row.get("test_fraction_of_reference") if self.share else row.get("test_return_mean")
        return value is not None and value >= self.target


HALLWAY22 = (
    "--env-arg",
    "groups=[[0,1],[2,3]]",
    "--env-arg",
    "chain_length=2",
    "--env-arg",
    "episode_limit=30",
)
GOALS = {
    # the maximum, 2, on 5 of 5 seeds within 50k steps
    "hallway22": Goal(("--env", "hallway", *HALLWAY22, "--partition", "groups"), 50_000, 2.0, False, 2_500),
    # 90% of the per-cart LQR's 1,800 within 300k steps
    "carts6": Goal(("--env", "multi_cartpole", "--partition", "singletons"), 300_000, 0.9, True, 10_000),
    # 90% of the landmark lookahead's 414.5 within 200k steps
    "bcn33": Goal(("--env", "bcn", "--partition", "singletons"), 200_000, 0.9, True, 10_000),
    # 4.5 of 5 on 3 of 3 seeds within 2M steps
    "hallway12": Goal(("--env", "hallway", "--partition", "groups"), 2_000_000, 4.5, False, 20_000),
}


def job(name: str, goal: Goal, seed: int, work: Path, extra: list[str]) -> Job:
    folder = work / f"{name}-seed{seed}"
    argv = [sys.executable, "-m", "studies.cli", "train", *goal.args, "--steps", str(goal.steps)]
    argv += ["--seed", str(seed), "--set", "threads=1", "--set", f"log_interval={goal.log_interval}", *extra]
    return Job(folder.name, (*argv, "--quiet", "--out", str(folder / "out")), folder)


def report(name: str, goal: Goal, seed: int, folder: Path) -> bool:
    rows = [r for r in read_rows(folder / "out" / "metrics.csv") if r.get("test_return_mean") is not None]
    if not rows:
        print(f"{name} seed {seed}: no greedy test was written (see {folder / 'log'})")
        return False
    first = next((r for r in rows if goal.reached(r)), None)
    best = max(r["test_return_mean"] for r in rows)
    absolute = evaluate(folder / "out" / "best.pt", 320, seed=3)
    print(
        f"{name} seed {seed}: {rows[-1]['t_env']:,} steps, "
        + (f"goal at {first['t_env']:,} steps / {first['wall_s']:.0f} s" if first else "goal not reached")
        + f", best test {best:.4g}, last {rows[-1]['test_return_mean']:.4g}, absolute {absolute.mean:.4g}"
        + (f" ({100 * absolute.fraction_of_reference:.1f}% of reference)" if absolute.reference else ""),
        flush=True,
    )
    return first is not None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--goals", nargs="+", choices=sorted(GOALS), default=["hallway22"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--parallel", type=int, default=2)
    parser.add_argument("--out", type=Path, help="where the runs go (default: a temporary folder)")
    parser.add_argument(
        "--locfac-arg",
        action="append",
        default=[],
        help="appended to every locfac train (--locfac-arg=--set ...)",
    )
    args = parser.parse_args()
    work = args.out or Path(tempfile.mkdtemp(prefix="locfac-recipe-"))
    cases = [(name, seed) for name in args.goals for seed in args.seeds]
    jobs = [job(name, GOALS[name], seed, work, args.locfac_arg) for name, seed in cases]
    run_queue(jobs, args.parallel)
    for name in args.goals:
        held = sum(report(n, GOALS[n], s, j.folder) for (n, s), j in zip(cases, jobs) if n == name)
        print(f"{name}: goal reached on {held} of {len(args.seeds)} seeds")


if __name__ == "__main__":
    main()
