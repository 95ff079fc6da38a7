"""What discovery's noise floor costs, alternated in one run, one thread each, one at a
time.  Rollout mode: ``locfac discover --mode rollout`` on this tree against a revision
from before the floor (the issue's bar: 1.5x).  Critic mode (``--mode batched``): this
tree with its placebo critics against ``--set critic_floor=false`` (bar: 2x).  Each
figure is the median over ``--repeats`` of discovery's own wall time (``wall_s`` in
discovery.json, no interpreter start-up).

    python -m benchmarks.floor_cost [--mode rollout] [--baseline-rev e867cd6] [--repeats 5]
    python -m benchmarks.floor_cost --mode batched --repeats 3 [--case "12"]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from benchmarks.worktree import ROOT, worktree

GOALS = {"rollout": 1.5, "batched": 2.0}
CASES = {  # per mode: (label, env arguments of `locfac discover`)
    "rollout": (
        ("bcn 3 x 3", ["--env", "bcn"]),
        ("multi_cartpole, 6 carts", ["--env", "multi_cartpole"]),
        ("multi_cartpole, 12 carts", ["--env", "multi_cartpole", "--env-arg", "n_agents=12"]),
        ("hallway, 12 agents", ["--env", "hallway"]),
    ),
    "batched": (
        ("multi_cartpole, 4 carts", ["--env", "multi_cartpole", "--env-arg", "n_agents=4"]),
        # what a user's 4-agent env gets: the general defaults' replay (4 updates per batch)
        (
            "multi_cartpole, 4 carts, 40k steps at 4 updates per batch",
            [
                "--env",
                "multi_cartpole",
                "--env-arg",
                "n_agents=4",
                "--steps",
                "40000",
                "--set",
                "updates_per_iteration=4",
            ],
        ),
        # from 12 agents on a rollout screen leaves the critics about 2N pairs, as many as
        # the placebos
        ("hallway, 12 agents", ["--env", "hallway"]),
        ("multi_cartpole, 12 carts", ["--env", "multi_cartpole", "--env-arg", "n_agents=12"]),
    ),
}


def wall_s(tree: Path, env_args: list[str], mode: str, out: Path) -> float:
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1"}
    command = [sys.executable, "-m", "studies.cli", "discover", *env_args, "--mode", mode]
    subprocess.run(
        [*command, "--quiet", "--out", str(out)], cwd=tree, env=env, check=True, capture_output=True
    )
    return json.loads((out / "discovery.json").read_text())["wall_s"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=sorted(GOALS), default="rollout")
    parser.add_argument(
        "--baseline-rev", default="e867cd6", help="rollout: a revision without the noise floor"
    )
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--case", help="only the cases whose label contains this")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="locfac-floor-"))
    worst = 0.0
    with contextlib.ExitStack() as stack:
        if args.mode == "rollout":
            baseline = stack.enter_context(worktree(args.baseline_rev, work / "baseline"))
            sides = ((args.baseline_rev, baseline, []), ("today", ROOT, []))
        else:
            sides = (("no floor", ROOT, ["--set", "critic_floor=false"]), ("placebos", ROOT, []))
        for label, env_args in (c for c in CASES[args.mode] if args.case is None or args.case in c[0]):
            times: dict[str, list[float]] = {name: [] for name, _, _ in sides}
            for k in range(args.repeats):
                for name, tree, extra in sides:
                    out = work / f"{name}-{label}-{k}".replace(" ", "_")
                    times[name].append(wall_s(tree, [*env_args, *extra], args.mode, out))
            (before, b), (after, t) = ((name, statistics.median(times[name])) for name, _, _ in sides)
            worst = max(worst, t / b)
            print(f"{label}: {before} {b:.2f} s, {after} {t:.2f} s, ratio {t / b:.2f}x", flush=True)
    goal = GOALS[args.mode]
    print(f"worst {worst:.2f}x (goal: at most {goal}x): {'met' if worst <= goal else 'NOT met'}")


if __name__ == "__main__":
    main()
