"""``locfac train`` on a VMAS scenario against the built-in bcn at the same agent count.

Each round runs two ``locfac train`` commands, one after the other in fresh processes, with
the same learner settings: ``vmas/SCENARIO`` with ``n_agents = rows x cols`` and bcn over
a ``rows x cols`` grid with its episode limit set to the scenario's ``max_steps``, both
over singleton blocks (kappa 0, since VMAS has no true graph to take neighbourhoods
from).  A run's rate is its env steps over its training wall time (``metrics.csv``'s
last row), so start-up and imports are left out.  The rounds alternate the order; the
figures are medians over rounds.

    python -m benchmarks.external_training [--scenario navigation] [--rows 2 --cols 3]
        [--steps 12800] [--rounds 3] [--alg locfacmac]
"""

from __future__ import annotations

import argparse
import csv
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path


def train_rate(env_args: list[str], common: list[str], out: Path) -> float:
    """Env-steps/s of one ``locfac train`` run: t_env / wall_s of its last metrics row."""
    command = [sys.executable, "-m", "studies.cli", "train", *env_args, *common, "--out", str(out), "--quiet"]
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    with open(out / "metrics.csv", newline="") as f:
        last = list(csv.DictReader(f))[-1]
    return float(last["t_env"]) / float(last["wall_s"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="navigation")
    parser.add_argument("--rows", type=int, default=2)
    parser.add_argument("--cols", type=int, default=3)
    parser.add_argument("--max-steps", type=int, default=100)
    parser.add_argument("--steps", type=int, default=12_800)
    parser.add_argument("--num-envs", type=int, default=32)
    parser.add_argument("--alg", default="locfacmac")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    n = args.rows * args.cols
    common = [
        "--alg", args.alg, "--kappa", "0", "--partition", "singletons",
        "--steps", str(args.steps), "--num-envs", str(args.num_envs),
        "--set", "threads=1", "--set", f"batch_size={args.num_envs}", "--set", "log_interval=1000000",
    ]  # fmt: skip
    envs = {
        f"vmas/{args.scenario}": [
            "--env", f"vmas/{args.scenario}",
            "--env-arg", f"n_agents={n}", "--env-arg", f"max_steps={args.max_steps}",
        ],
        "bcn": [
            "--env", "bcn", "--env-arg", f"rows={args.rows}", "--env-arg", f"cols={args.cols}",
            "--env-arg", f"episode_limit={args.max_steps}",
        ],
    }  # fmt: skip
    print(
        f"{args.alg}, {n} agents, {args.steps} env steps per run, {args.num_envs} copies, 1 thread; "
        f"{platform.processor() or platform.machine()}"
    )
    rates: dict[str, list[float]] = {name: [] for name in envs}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            order = list(envs) if r % 2 == 0 else list(envs)[::-1]
            for name in order:
                rate = train_rate(envs[name], common, Path(tmp) / f"{r}-{name.replace('/', '-')}")
                rates[name].append(rate)
                print(f"round {r}: {name} {rate:,.0f} env-steps/s", flush=True)
    vmas_name = f"vmas/{args.scenario}"
    ours, theirs = statistics.median(rates[vmas_name]), statistics.median(rates["bcn"])
    print(
        f"median: {vmas_name} {ours:,.0f} env-steps/s, bcn {theirs:,.0f} env-steps/s, "
        f"{vmas_name} / bcn = {ours / theirs:.2f}"
    )


if __name__ == "__main__":
    main()
