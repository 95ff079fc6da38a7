"""What rollout discovery's noise floor costs: ``locfac discover --mode rollout`` on this
tree against a revision from before the floor, alternated in one run, one thread each,
one at a time.  Each figure is the median over ``--repeats`` of discovery's own wall time
(``wall_s`` in discovery.json, no interpreter start-up).  The issue's bar is 1.5x.

    python -m benchmarks.floor_cost [--baseline-rev e867cd6] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from benchmarks.worktree import ROOT, worktree

GOAL = 1.5
CASES = (  # (label, env arguments of `locfac discover`)
    ("bcn 3 x 3", ["--env", "bcn"]),
    ("multi_cartpole, 6 carts", ["--env", "multi_cartpole"]),
    ("multi_cartpole, 12 carts", ["--env", "multi_cartpole", "--env-arg", "n_agents=12"]),
    ("hallway, 12 agents", ["--env", "hallway"]),
)


def wall_s(tree: Path, env_args: list[str], out: Path) -> float:
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1"}
    command = [sys.executable, "-m", "studies.cli", "discover", *env_args, "--mode", "rollout"]
    subprocess.run(
        [*command, "--quiet", "--out", str(out)], cwd=tree, env=env, check=True, capture_output=True
    )
    return json.loads((out / "discovery.json").read_text())["wall_s"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-rev", default="e867cd6", help="a revision without the noise floor")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="locfac-floor-"))
    worst = 0.0
    with worktree(args.baseline_rev, work / "baseline") as baseline:
        for label, env_args in CASES:
            times: dict[str, list[float]] = {"baseline": [], "today": []}
            for k in range(args.repeats):
                for side, tree in (("baseline", baseline), ("today", ROOT)):
                    times[side].append(wall_s(tree, env_args, work / f"{side}-{label}-{k}".replace(" ", "_")))
            b, t = statistics.median(times["baseline"]), statistics.median(times["today"])
            worst = max(worst, t / b)
            print(
                f"{label}: {args.baseline_rev} {b:.2f} s, today {t:.2f} s, today / baseline {t / b:.2f}x",
                flush=True,
            )
    print(f"worst {worst:.2f}x (goal: at most {GOAL}x): {'met' if worst <= GOAL else 'NOT met'}")


if __name__ == "__main__":
    main()
