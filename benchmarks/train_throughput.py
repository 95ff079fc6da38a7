"""Training throughput of the learners, and the batched parts against per-module loops.

Four measurements, all taken side by side in this one run (medians of ``--repeats``
timed blocks; torch on ``--threads`` threads):

(a) end-to-end training env-steps/s (collect ``num_envs`` episodes, store them, one
    learner update of ``batch_size`` episodes, repeat) for every algorithm on every env
    at the paper's settings, each in a fresh subprocess so (d) its peak memory (max
    RSS) is its own.  Exploration is at its starting value (epsilon 1), as at the start
    of a run.  For Loc-FACMAC on the 12-agent hallway also a real ``train()`` run,
    logging and greedy tests included.
(b) the K block mixers in one batched call versus a Python loop over K separate
    single-block mixer modules (how LOMAQ's code runs them), N = K = 12, forward and
    backward, the hallway's state size, at several numbers of rows per call (a learner
    update of 64 hallway episodes is about 1700 rows; acting is 8).
(c) the per-agent recurrent nets batched over agents versus a loop over N single-agent
    modules, a whole-episode unroll forward and backward.

    python -m benchmarks.train_throughput [--repeats 5] [--threads 1] [--quick]
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import torch

from locfacmac.acting import AgentActor
from locfacmac.algorithms import ALGORITHMS
from locfacmac.buffer import collect_episodes
from locfacmac.mixer import BlockMixers
from locfacmac.networks import RecurrentAgents
from locfacmac.train_config import resolve_train_config
from locfacmac.training import build_run, train

ENVS = ("hallway", "multi_cartpole", "bcn")
GOAL_STEPS_PER_S = 3000  # locfacmac, 12-agent hallway, 2 cores
GOAL_MIXER_RATIO = 3.0


def timed(fn, repeats: int) -> float:
    """Median seconds of ``fn()`` over ``repeats`` calls, after one warm-up call."""
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def training_rate(env: str, alg: str, num_envs: int, repeats: int, iterations: int, threads: int) -> dict:
    """(a) in this process: median env-steps/s over blocks of ``iterations`` iterations."""
    config = resolve_train_config(
        {"env": env, "alg": alg, "num_envs": num_envs, "buffer_episodes": 1000, "threads": threads}
    )
    run = build_run(config)
    actor = AgentActor(run.learner.policy, run.learner.inputs)
    counted = [0]

    def collect() -> None:
        actor.reset(config.num_envs)
        batch = collect_episodes(run.env, lambda obs, s, t: actor(obs, 1.0, run.generator))
        run.buffer.insert(batch)
        counted[0] += int(batch.mask.sum())

    while len(run.buffer) < config.batch_size:
        collect()

    def block() -> None:
        for _ in range(iterations):
            collect()
            run.learner.update(run.buffer.sample(config.batch_size, run.generator), run.generator)

    rates = []
    block()  # warm-up
    for _ in range(repeats):
        counted[0] = 0
        start = time.perf_counter()
        block()
        rates.append(counted[0] / (time.perf_counter() - start))
    return {
        "env": env,
        "alg": alg,
        "num_envs": num_envs,
        "steps_per_s": statistics.median(rates),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def full_run_rate(steps: int, num_envs: int, threads: int) -> dict:
    """A real ``train()`` run (logging, greedy tests, checkpoints) of locfacmac on the 12-agent hallway."""
    config = resolve_train_config(
        {
            "env": "hallway",
            "alg": "locfacmac",
            "steps": steps,
            "num_envs": num_envs,
            "threads": threads,
            "log_interval": max(steps // 5, 1),
            "checkpoint_interval": steps,
        }
    )
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        result = train(config, out, show_progress=False)
        wall = time.perf_counter() - start
    return {
        "steps": result.t_env,
        "wall_s": wall,
        "steps_per_s": result.t_env / wall,
        "updates": result.updates,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def in_subprocess(args: list[str], threads: int) -> dict:
    command = [sys.executable, "-m", "benchmarks.train_throughput", "--threads", str(threads), *args]
    done = subprocess.run(command, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def mixer_ratio(repeats: int, rows: int = 64 * 50) -> tuple[float, float]:
    """(b): seconds per forward+backward, batched K mixers and a loop over K modules."""
    N = K = 12
    state_dim = 12 * 6
    hoods = [tuple(sorted({k, (k + 1) % N, (k - 1) % N})) for k in range(K)]
    batched = BlockMixers(hoods, N, state_dim)
    loop = [BlockMixers([tuple(range(len(h)))], len(h), state_dim) for h in hoods]
    q = torch.randn(rows, N, requires_grad=True)
    s = torch.randn(rows, state_dim)

    def run_batched() -> None:
        batched(q, s).sum().backward()

    def run_loop() -> None:
        total = sum(m(q[:, list(h)], s).sum() for m, h in zip(loop, hoods))
        total.backward()

    return timed(run_batched, repeats), timed(run_loop, repeats)


def agents_ratio(repeats: int, B: int = 64, T: int = 30, N: int = 12) -> tuple[float, float]:
    """(c): seconds per unroll forward+backward, batched over agents and a loop over N modules."""
    in_dim, A = 6 + 3, 3
    batched = RecurrentAgents(N, in_dim, A)
    loop = [RecurrentAgents(1, in_dim, A) for _ in range(N)]
    x = torch.randn(B, T, N, in_dim)
    lengths = torch.randint(1, T + 1, (B,))

    def run_batched() -> None:
        batched.unroll(x, lengths).square().sum().backward()

    def run_loop() -> None:
        total = sum(m.unroll(x[:, :, i : i + 1], lengths).square().sum() for i, m in enumerate(loop))
        total.backward()

    return timed(run_batched, repeats), timed(run_loop, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--iterations", type=int, default=4, help="iterations per timed block in (a)")
    parser.add_argument("--quick", action="store_true", help="only hallway and the three headline algorithms")
    parser.add_argument("--full-steps", type=int, default=30_000, help="env steps of the real train() run")
    parser.add_argument("--one", nargs=3, metavar=("ENV", "ALG", "NUM_ENVS"), help=argparse.SUPPRESS)
    parser.add_argument("--full", type=int, metavar="NUM_ENVS", help=argparse.SUPPRESS)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    if args.one:
        env, alg, n = args.one
        result = training_rate(env, alg, int(n), args.repeats, args.iterations, args.threads)
        print(json.dumps(result))
        return
    if args.full:
        print(json.dumps(full_run_rate(args.full_steps, args.full, args.threads)))
        return

    print(
        f"machine: {platform.processor() or platform.machine()}, {torch.get_num_threads()} torch thread(s), "
        f"torch {torch.__version__}; medians of {args.repeats} blocks"
    )
    envs = ("hallway",) if args.quick else ENVS
    algs = ("locfacmac", "facmac", "qmix") if args.quick else tuple(ALGORITHMS)
    print("\n(a) end-to-end training env-steps/s (collect num_envs episodes + one update), and (d) peak RSS")
    print(f"{'env':<15}{'alg':<11}{'num_envs':>9}{'env-steps/s':>13}{'peak MB':>9}")
    headline = {}
    for env in envs:
        for alg in algs:
            for n in (8, 32) if env == "hallway" else (8,):
                r = in_subprocess(
                    [
                        "--one",
                        env,
                        alg,
                        str(n),
                        "--repeats",
                        str(args.repeats),
                        "--iterations",
                        str(args.iterations),
                    ],
                    args.threads,
                )
                print(
                    f"{env:<15}{alg:<11}{n:>9}{r['steps_per_s']:>13,.0f}{r['peak_rss_mb']:>9,.0f}", flush=True
                )
                if env == "hallway" and alg == "locfacmac":
                    headline[n] = r["steps_per_s"]
    for n in (8, 32):
        r = in_subprocess(["--full", str(n), "--full-steps", str(args.full_steps)], args.threads)
        print(
            f"train() locfacmac hallway num_envs={n}: {r['steps']} env steps in {r['wall_s']:.1f} s = "
            f"{r['steps_per_s']:,.0f} env-steps/s ({r['updates']} updates), peak {r['peak_rss_mb']:,.0f} MB"
        )
        headline[f"train() {n}"] = r["steps_per_s"]
    for key, rate in headline.items():
        verdict = "meets" if rate >= GOAL_STEPS_PER_S else "MISSES"
        print(
            f"goal >= {GOAL_STEPS_PER_S} env-steps/s for locfacmac on 12-agent hallway, num_envs {key}: "
            f"{rate:,.0f} ({verdict})"
        )

    print("\n(b) 12 block mixers, N = 12, forward+backward, by rows (steps) per call")
    for rows in (64, 320, 1700, 3200):
        batched, looped = mixer_ratio(args.repeats, rows)
        ratio = looped / batched
        print(
            f"  {rows:>5} rows: batched {batched * 1e3:.2f} ms, loop over 12 modules {looped * 1e3:.2f} ms: "
            f"{ratio:.1f}x ({'meets' if ratio >= GOAL_MIXER_RATIO else 'MISSES'} the {GOAL_MIXER_RATIO:.0f}x goal)"
        )
    batched, looped = agents_ratio(args.repeats)
    print(
        f"(c) 12 recurrent agent nets, 64 episodes x 30 steps, unroll forward+backward: batched "
        f"{batched * 1e3:.1f} ms, loop over 12 modules {looped * 1e3:.1f} ms: {looped / batched:.1f}x"
    )


if __name__ == "__main__":
    main()
