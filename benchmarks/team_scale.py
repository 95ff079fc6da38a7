"""Training cost as the team grows: env steps/s, agent-steps/s and peak memory at each N.

Each (size, variant) cell is a real ``train()`` run of ``--steps`` env steps (greedy tests
and checkpoints included) in a fresh subprocess, so its peak RSS is its own; cells run one
after the other, so their ratios are measured on the same machine in the same run.  A
variant is ``ALG:READS``, the algorithm and what its block mixers read (``state``, the
paper's global state, or ``neighbourhood``, the observations of N_kappa(J)), both at 64
pieces per update, or ``recipe``: the default recipe's own choice for a team of that
size (fewer pieces and neighbourhood reads above 12 agents).  The last
column divides each cell's seconds per agent-step by the smallest team's in the same
variant: the issue's goal is that it does not grow with N.  ``--profile`` adds each
cell's heaviest functions by own time (cProfile), the record of what dominates.

    python -m benchmarks.team_scale --env multi_cartpole --sizes 6 12 24 48 100 \\
        --variants locfacmac:state locfacmac:neighbourhood locfacmac:recipe facmac:state --steps 12000

Sizes are carts for multi_cartpole and the side of the square grid for bcn.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import resource
import subprocess
import sys
import tempfile
import time

from benchmarks.finite_check import cpu_line
from locfacmac.train_config import resolve_train_config
from locfacmac.training import train


def env_args(env: str, size: int) -> dict:
    if env == "bcn":
        return {"rows": size, "cols": size}
    if env == "multi_cartpole":
        return {"n_agents": size}
    raise SystemExit(f"team_scale: sizes are defined for multi_cartpole and bcn, not {env}")


def one_cell(env: str, size: int, variant: str, steps: int, threads: int, profile: int) -> dict:
    alg, reads = variant.split(":")
    config = resolve_train_config(
        {
            "env": env,
            "env_args": env_args(env, size),
            "alg": alg,
            "partition": "singletons" if alg.startswith("loc") else "single",
            "steps": steps,
            "threads": threads,
            "log_interval": steps,
            "checkpoint_interval": steps,
            "logger": "none",
            # "recipe": what `locfac train` picks at this N (locfacmac.train_config.recipe_for_team);
            # otherwise these reads at the 64 pieces of a small team's recipe
            **({} if reads == "recipe" else {"mixer_reads": reads, "batch_size": 64}),
        }
    )
    profiler = cProfile.Profile() if profile else None
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        if profiler:
            profiler.enable()
        result = train(config, out, show_progress=False)
        if profiler:
            profiler.disable()
        wall = time.perf_counter() - start
    n_agents = size * size if env == "bcn" else size
    cell = {
        "size": size,
        "agents": n_agents,
        "variant": variant,
        "env_steps": result.t_env,
        "updates": result.updates,
        "wall_s": wall,
        "steps_per_s": result.t_env / wall,
        "agent_steps_per_s": result.t_env * n_agents / wall,
        "peak_rss_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2,
    }
    if profiler:
        stats = pstats.Stats(profiler)
        rows = sorted(stats.stats.items(), key=lambda item: item[1][2], reverse=True)[:profile]  # own time
        cell["heaviest"] = [[pstats.func_std_string(func), round(data[2], 2)] for func, data in rows]
    return cell


def in_subprocess(args: argparse.Namespace, size: int, variant: str) -> dict:
    command = [
        sys.executable, "-m", "benchmarks.team_scale", "--one", "--env", args.env, "--sizes", str(size),
        "--variants", variant, "--steps", str(args.steps), "--threads", str(args.threads),
        "--profile", str(args.profile),
    ]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--env", default="multi_cartpole")
    parser.add_argument("--sizes", type=int, nargs="+", default=[6, 12, 24, 48, 100])
    parser.add_argument(
        "--variants", nargs="+", default=["locfacmac:state", "locfacmac:neighbourhood", "facmac:state"]
    )
    parser.add_argument("--steps", type=int, default=12_000)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--profile", type=int, default=0, help="list each cell's K heaviest functions")
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(
            json.dumps(
                one_cell(args.env, args.sizes[0], args.variants[0], args.steps, args.threads, args.profile)
            )
        )
        return
    print(f"{cpu_line()}, torch threads {args.threads}, {args.steps} env steps a cell")
    print(
        f"{'variant':<26}{'N':>5}{'env steps/s':>13}{'agent-steps/s':>15}{'updates':>9}{'peak RSS':>10}{'s/agent-step vs first':>23}"
    )
    first: dict[str, float] = {}
    for variant in args.variants:
        for size in args.sizes:
            cell = in_subprocess(args, size, variant)
            per_agent_step = 1 / cell["agent_steps_per_s"]
            ratio = per_agent_step / first.setdefault(variant, per_agent_step)
            print(
                f"{variant:<26}{cell['agents']:>5}{cell['steps_per_s']:>13.1f}{cell['agent_steps_per_s']:>15.0f}"
                f"{cell['updates']:>9}{cell['peak_rss_gb']:>9.2f}G{ratio:>22.2f}x",
                flush=True,
            )
            for name, seconds in cell.get("heaviest", []):
                print(f"      {seconds:>8.2f} s  {name}")


if __name__ == "__main__":
    main()
