"""Wall time to a share of the reference return: an earlier revision's defaults against today's.

    python -m benchmarks.time_to_return --env multi_cartpole --alg locfacmac --partition singletons \
        --steps 500000 --seeds 0,1,2 [--baseline-rev 450c60f] [--set KEY=VALUE ...]

For each seed it trains the same algorithm twice, side by side on the two cores (one
torch thread each): once in a temporary git worktree of ``--baseline-rev`` with that
revision's defaults, once in this tree with today's.  It reads the greedy test returns
of each ``metrics.csv`` and prints, per run, the env steps and wall seconds to the first
test at 50% and 90% of the env's reference return (``locfac envs reference``), then the
medians and the ratio baseline / today.  ``--set`` applies to both sides (a setting the
baseline does not know makes its run fail).  The two runs of a seed share the machine,
so their wall times are comparable; different seeds run one after another.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from benchmarks.worktree import ROOT, worktree
from groundwork.settings import parse_pairs
from groundwork.tables import read_rows
from locfacmac.envs.reference import reference_return


def train_argv(args: argparse.Namespace, seed: int, out: Path) -> list[str]:
    argv = [
        sys.executable,
        "-m",
        "studies.cli",
        "train",
        "--env",
        args.env,
        "--alg",
        args.alg,
        "--steps",
        str(args.steps),
        "--seed",
        str(seed),
        "--quiet",
        "--out",
        str(out),
        "--set",
        "threads=1",
        "--set",
        f"log_interval={args.log_interval}",
        "--set",
        "checkpoint_interval=100000000",
    ]
    for pair in args.env_arg:
        argv += ["--env-arg", pair]
    if args.partition:
        argv += ["--partition", args.partition]
    for pair in args.set:
        argv += ["--set", pair]
    return argv


def reached(metrics: Path, reference: float, share: float) -> tuple[float, float]:
    """``(env steps, wall s)`` of the first greedy test at ``share`` of ``reference`` or above."""
    for row in read_rows(metrics):
        if row["test_return_mean"] is not None and row["test_return_mean"] >= share * reference:
            return float(row["t_env"]), float(row["wall_s"])
    return float("nan"), float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--env", required=True)
    parser.add_argument("--env-arg", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--alg", default="locfacmac")
    parser.add_argument("--partition")
    parser.add_argument("--steps", type=int, default=500_000)
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--log-interval", type=int, default=10_000)
    parser.add_argument(
        "--baseline-rev", default="450c60f", help="the revision whose defaults are the baseline"
    )
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="for both sides")
    args = parser.parse_args()
    env_args = parse_pairs(args.env_arg, "--env-arg", strings=False)
    reference = reference_return(args.env, env_args).mean
    seeds = [int(s) for s in args.seeds.split(",")]
    work = Path(tempfile.mkdtemp(prefix="locfac-ttr-"))
    found: dict[str, list[tuple[float, float, float, float]]] = {"baseline": [], "today": []}
    with worktree(args.baseline_rev, work / "baseline") as baseline:
        for seed in seeds:
            procs = {}
            for side, tree in (("baseline", baseline), ("today", ROOT)):
                out = work / f"{side}-seed{seed}"
                env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1"}
                procs[side] = (
                    subprocess.Popen(
                        train_argv(args, seed, out), cwd=tree, env=env, stdout=subprocess.DEVNULL
                    ),
                    out,
                )
            for side, (proc, out) in procs.items():
                if proc.wait() != 0:
                    raise SystemExit(f"the {side} run of seed {seed} failed (exit {proc.returncode})")
                t50, w50 = reached(out / "metrics.csv", reference, 0.5)
                t90, w90 = reached(out / "metrics.csv", reference, 0.9)
                last = read_rows(out / "metrics.csv")[-1]
                found[side].append((t50, w50, t90, w90))
                print(
                    f"seed {seed} {side:8}: 50% at {t50:,.0f} steps / {w50:,.0f} s; 90% at {t90:,.0f} steps / "
                    f"{w90:,.0f} s; last test {last['test_return_mean']:.4g} at {last['t_env']:,} steps "
                    f"in {last['wall_s']:,.0f} s",
                    flush=True,
                )

    def median(side: str, k: int) -> float:
        values = [r[k] for r in found[side] if r[k] == r[k]]  # NaN: never reached
        return statistics.median(values) if len(values) == len(found[side]) else float("nan")

    print(
        f"{args.alg} on {' '.join(filter(None, [args.env, str(env_args or '')]))}, reference {reference:.4g}, "
        f"seeds {seeds}, one thread "
        "each, the two sides of a seed side by side"
    )
    for k, name in ((1, "wall s to 50%"), (3, "wall s to 90%"), (0, "steps to 50%"), (2, "steps to 90%")):
        b, t = median("baseline", k), median("today", k)
        print(
            f"  {name}: baseline {b:,.0f}, today {t:,.0f}, ratio {b / t:.2f}x"
            if t == t and b == b
            else f"  {name}: baseline {b:,.0f}, today {t:,.0f} (NaN: not reached on every seed)"
        )


if __name__ == "__main__":
    main()
