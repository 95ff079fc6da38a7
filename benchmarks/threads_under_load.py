"""How a training run's wall time holds up when the machine is busy, per thread setting.

    python -m benchmarks.threads_under_load [--repeats 3] [--steps 3000] [--busy 0,1,2]

Runs ``locfac train`` (locfacmac on the 2 x 2 hallway) with the default threads (1), with
``--set threads=2``, and with 2 threads under ``OMP_WAIT_POLICY=PASSIVE``, each on an idle
machine and beside 1 and 2 CPU-bound processes (pure-Python spin loops, one core each).
Conditions are interleaved over the repeats; it prints the median wall time of each and
its ratio to the same setting on the idle machine.  Run it with nothing else on the machine.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SETTINGS = {
    "default (1 thread)": ([], {}),
    "threads=2": (["--set", "threads=2"], {}),
    "threads=2, PASSIVE": (["--set", "threads=2"], {"OMP_WAIT_POLICY": "PASSIVE"}),
}


def one_run(steps: int, extra: list[str], env: dict[str, str]) -> float:
    with tempfile.TemporaryDirectory() as out:
        argv = [
            sys.executable,
            "-m",
            "studies.cli",
            "train",
            "--env",
            "hallway",
            "--env-arg",
            "groups=[[0,1],[2,3]]",
            "--env-arg",
            "chain_length=2",
            "--env-arg",
            "episode_limit=30",
            "--alg",
            "locfacmac",
            "--steps",
            str(steps),
            "--num-envs",
            "4",
            "--set",
            "batch_size=32",
            "--set",
            f"log_interval={steps}",
            "--set",
            f"checkpoint_interval={steps}",
            "--quiet",
            "--out",
            str(Path(out) / "run"),
            *extra,
        ]
        start = time.perf_counter()
        subprocess.run(argv, env=env, check=True, stdout=subprocess.DEVNULL)
        return time.perf_counter() - start


def busy(n: int) -> list[subprocess.Popen]:
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--busy", default="0,1,2", help="numbers of busy processes beside the run")
    args = parser.parse_args()
    loads = [int(x) for x in args.busy.split(",")]
    base = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    base.pop("OMP_WAIT_POLICY", None)
    times: dict[tuple[str, int], list[float]] = {}
    for _ in range(args.repeats):
        for load in loads:
            spinners = busy(load)
            try:
                for name, (extra, env) in SETTINGS.items():
                    times.setdefault((name, load), []).append(one_run(args.steps, extra, {**base, **env}))
            finally:
                for p in spinners:
                    p.kill()
                    p.wait()
    print(f"locfac train, locfacmac, 2 x 2 hallway, {args.steps} steps; median of {args.repeats} (s)")
    print(
        "| setting | "
        + " | ".join(f"{n} busy" for n in loads)
        + " | "
        + " | ".join(f"{n} busy / idle" for n in loads if n)
        + " |"
    )
    print("|---" * (1 + len(loads) + sum(1 for n in loads if n)) + "|")
    for name in SETTINGS:
        med = {n: statistics.median(times[(name, n)]) for n in loads}
        cells = [f"{med[n]:.1f}" for n in loads] + [f"{med[n] / med[loads[0]]:.2f}x" for n in loads if n]
        print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
