"""What the non-finite check on collected episodes costs (``locfacmac.env_faults``).

For each env, at the number of copies a training run collects with, one ``collect_episodes``
under random play (which includes the check) is timed against the check alone on the
batch it returned, side by side in this one run, on one thread.  The share is the check's
median time over the collection's median time without it: an upper bound on what it adds
to training, whose iterations also hold the updates.  The issue's bar is 2%.

    python -m benchmarks.finite_check [--repeats 21]
"""

from __future__ import annotations

import argparse
import platform

import torch

from benchmarks.train_throughput import timed
from locfacmac.buffer import collect_episodes
from locfacmac.env_faults import check_finite
from locfacmac.envs import make_env

# (env, settings, copies): the defaults a run collects with, and a wide batch
CASES = (
    ("hallway", {}, 8),
    ("hallway", {}, 64),
    ("multi_cartpole", {}, 8),
    ("bcn", {}, 8),
    ("bcn", {"rows": 6, "cols": 6}, 64),
)
GOAL = 0.02


def measure(name: str, settings: dict, copies: int, repeats: int) -> tuple[float, float]:
    env = make_env(name, num_envs=copies, seed=0, autoreset_mode="disabled", **settings)
    generator = torch.Generator().manual_seed(0)
    play = lambda obs, state, t: env.random_actions(generator)  # noqa: E731
    batch = collect_episodes(env, play)
    collect = timed(lambda: collect_episodes(env, play), repeats)
    check = timed(
        lambda: check_finite(env, rewards=batch.rewards, observations=batch.obs, state=batch.state), repeats
    )
    return collect, check


def cpu_line() -> str:
    """The CPU's model name and whether it has AVX-512 (figures differ between CPUs)."""
    info = open("/proc/cpuinfo").read() if platform.system() == "Linux" else ""
    model = next(
        (line.split(":", 1)[1].strip() for line in info.splitlines() if line.startswith("model name")), ""
    )
    return f"{model or platform.machine()}, {'AVX-512' if 'avx512f' in info else 'no AVX-512'}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=21)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(
        f"{platform.processor() or platform.machine()}, torch {torch.__version__}, 1 thread, medians of {args.repeats}"
    )
    print(f"{'env':<28} {'copies':>6} {'collect ms':>11} {'check ms':>9} {'share':>7}")
    worst = 0.0
    for name, settings, copies in CASES:
        collect, check = measure(name, settings, copies, args.repeats)
        share = check / max(collect - check, 1e-12)
        worst = max(worst, share)
        label = name + ("" if not settings else " " + ",".join(f"{k}={v}" for k, v in settings.items()))
        print(f"{label:<28} {copies:>6} {collect * 1e3:>11.2f} {check * 1e3:>9.3f} {share:>7.2%}")
    print(f"worst share {worst:.2%} (goal: under {GOAL:.0%}): {'met' if worst < GOAL else 'NOT met'}")


if __name__ == "__main__":
    main()
