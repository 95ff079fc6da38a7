"""`locfac train` side by side with BenchMARL on a VMAS task, at equal wall time.

Every run gets ``--seconds`` of wall time and one thread (``OMP_NUM_THREADS=1``,
``threads=1``); ``--parallel`` of them (2) run at a time, a queue starting the next as one
ends, so each shares the machine with one other.  Both sides test the greedy policy on 32
episodes every 12,000 env steps.  For every run it prints the best and the last greedy
return per agent, the env steps, and the run's own wall time (start-up excluded on both
sides) to the first test at ``--target`` per agent; then the medians over seeds.

The task (``--task``) is one of BenchMARL's own VMAS task configs, with the same settings on
our side (:data:`TASKS`): ``vmas/navigation`` (the default: 3 agents, 100 steps, collisions
on, one goal per agent, ``shared_rew`` false) or ``vmas/balance`` (4 agents carry a package
up to a goal, 100 steps; one reward shared by the team, which we split evenly and BenchMARL
gives every agent whole, so a return "per agent" is the team's there).  ``outcomes.json``
keeps every run's tests (env steps, wall time, return per agent), so a time to another
return can be read off later.  BenchMARL is not a dependency: install it in a
virtual environment of its own and pass its interpreter (BENCHMARKS.md, "Learning out of
the box"):

    python3.11 -m venv /work/benchmarl-venv
    /work/benchmarl-venv/bin/pip install torch==2.13.0
    /work/benchmarl-venv/bin/pip install benchmarl==1.5.2 vmas
    python -m benchmarks.peer_benchmarl --benchmarl-python /work/benchmarl-venv/bin/python \\
        --runs benchmarl:mappo locfac:continuous locfac:discrete --seeds 0 1 2 --out /tmp/peer

``benchmarl:ALG`` is BenchMARL's ``ALG`` at its defaults (60 copies per worker), in the
actions it prefers; ``benchmarl:ALG:discrete`` sets its ``prefer_continuous_actions`` false
(``benchmarl:ALG:continuous`` true); ``locfac:ACTIONS`` is ``locfac train --env TASK`` at
the default recipe with continuous or discrete actions; ``--locfac-arg`` appends to every ``locfac train``
(``--locfac-arg=--alg --locfac-arg=facmac``).
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import yaml

from benchmarks.run_queue import Job, run_queue


@dataclass(frozen=True)
class Task:
    env_args: tuple[tuple[str, str], ...]  # ours, as --env-arg values: BenchMARL's task config
    shared: bool  # one team reward: BenchMARL gives it to every agent, we split it evenly
    target: float  # the return per agent to time, by default

    @property
    def n_agents(self) -> int:
        return int(dict(self.env_args)["n_agents"])


TASKS = {
    "vmas/navigation": Task((("n_agents", "3"), ("max_steps", "100")), False, 0.8),
    "vmas/balance": Task(
        (
            ("n_agents", "4"),
            ("max_steps", "100"),
            ("random_package_pos_on_line", "true"),
            ("package_mass", "5"),
            ("rewards", '"shared"'),
        ),
        True,
        40.0,  # about 90% of what BenchMARL's MAPPO reached there in 540 s (BENCHMARKS.md)
    ),
}
# BenchMARL's algorithms that act in continuous actions here (its prefer_continuous_actions)
BENCHMARL_CONTINUOUS = ("mappo", "ippo", "maddpg", "iddpg", "masac", "isac")
EVAL_EVERY = 12_000


@dataclass
class Outcome:
    side: str  # "benchmarl" or "locfac"
    algorithm: str
    actions: str
    seed: int
    env_steps: int
    best: float  # best greedy test return per agent
    last: float
    wall_s_to_target: float | None  # the run's own clock at its first test at the target
    tests: int
    steps_per_s: float  # env steps per second of the run's own clock, tests included
    points: list[tuple[int, float, float]]  # every test: env steps, wall time, return per agent


def benchmarl_actions(alg: str) -> str:
    """The actions BenchMARL's ``alg`` takes on VMAS at its defaults."""
    return "continuous" if alg in BENCHMARL_CONTINUOUS else "discrete"


def benchmarl_command(python: str, alg: str, actions: str, task: str, seed: int, out: Path) -> list[str]:
    command = [
        python, "-m", "benchmarl.run", f"algorithm={alg}", f"task={task}", f"seed={seed}",
        "experiment.loggers=[csv]", "experiment.render=false",
        "experiment.on_policy_n_envs_per_worker=60", "experiment.off_policy_n_envs_per_worker=60",
        f"experiment.evaluation_interval={EVAL_EVERY}", "experiment.evaluation_episodes=32",
        "experiment.max_n_frames=100000000", f"experiment.save_folder={out}",
    ]  # fmt: skip
    if actions != benchmarl_actions(alg):
        command.append(f"experiment.prefer_continuous_actions={str(actions == 'continuous').lower()}")
    return command


def locfac_command(task: str, actions: str, seed: int, out: Path, extra: list[str]) -> list[str]:
    command = [sys.executable, "-m", "studies.cli", "train", "--env", task, "--steps", "100000000"]
    for key, value in TASKS[task].env_args:
        command += ["--env-arg", f"{key}={value}"]
    if actions == "continuous":
        command += ["--env-arg", 'actions="continuous"']
    return command + [
        "--seed", str(seed), "--set", "threads=1", "--set", f"log_interval={EVAL_EVERY}",
        "--quiet", "--out", str(out), *extra,
    ]  # fmt: skip


def first_at(points: list[tuple[int, float, float]], target: float) -> float | None:
    """The wall time of the first (steps, wall_s, return) point at ``target`` or above."""
    return next((wall for _, wall, value in points if value >= target), None)


def outcome(side: str, alg: str, actions: str, seed: int, points: list, target: float) -> Outcome:
    if not points:
        raise SystemExit(f"{side} {alg} {actions} seed {seed}: no greedy test was written")
    values = [value for _, _, value in points]
    return Outcome(
        side,
        alg,
        actions,
        seed,
        points[-1][0],
        max(values),
        values[-1],
        first_at(points, target),
        len(points),
        points[-1][0] / points[-1][1],
        points,
    )


def scalar(folder: Path, name: str) -> dict[int, float]:
    with open(folder / f"{name}.csv") as f:
        return {int(float(row[0])): float(row[1]) for row in csv.reader(f) if row}


def benchmarl_points(out: Path) -> list[tuple[int, float, float]]:
    """BenchMARL's tests: its eval CSV's first column is the iteration, read against the
    iteration's total frames and total time (``scalars/`` of its experiment folder)."""
    folders = list(out.glob("*/*/scalars"))
    if len(folders) != 1:
        raise SystemExit(f"{out}: expected one BenchMARL experiment, found {len(folders)}")
    returns = scalar(folders[0], "eval_agents_reward_episode_reward_mean")
    frames = scalar(folders[0], "counters_total_frames")
    wall = scalar(folders[0], "timers_total_time")
    return [(int(frames[i]), wall[i], returns[i]) for i in sorted(returns) if i in frames and i in wall]


def locfac_points(out: Path, task: Task) -> list[tuple[int, float, float]]:
    """Our tests; the team's return over its agents, unless one reward is the team's."""
    with open(out / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    per = 1 if task.shared else task.n_agents
    return [
        (int(r["t_env"]), float(r["wall_s"]), float(r["test_return_mean"]) / per)
        for r in rows
        if r.get("test_return_mean")
    ]


@dataclass(frozen=True)
class Run:
    side: str  # "benchmarl" or "locfac"
    what: str  # BenchMARL's algorithm, or "locfac"
    actions: str  # "continuous" or "discrete"
    seed: int

    @classmethod
    def parse(cls, kind: str, seed: int) -> Run:
        """``benchmarl:ALG``, ``benchmarl:ALG:ACTIONS`` or ``locfac:ACTIONS``."""
        parts = kind.split(":")
        if parts[0] == "benchmarl" and len(parts) in (2, 3):
            actions = parts[2] if len(parts) == 3 else benchmarl_actions(parts[1])
            run = cls("benchmarl", parts[1], actions, seed)
        elif parts[0] == "locfac" and len(parts) == 2:
            run = cls("locfac", "locfac", parts[1], seed)
        else:
            raise ValueError(f"a run is benchmarl:ALG[:ACTIONS] or locfac:ACTIONS, got {kind!r}")
        if run.actions not in ("continuous", "discrete"):
            raise ValueError(f"a run's actions are continuous or discrete, got {run.actions!r} in {kind!r}")
        return run

    def job(self, args: argparse.Namespace) -> Job:
        if self.side == "benchmarl":
            named = (
                self.what if self.actions == benchmarl_actions(self.what) else f"{self.what}-{self.actions}"
            )
            folder = args.out / f"benchmarl-{named}-seed{self.seed}"
            (folder / "out").mkdir(parents=True)  # BenchMARL wants its save folder to exist
            argv = benchmarl_command(
                args.benchmarl_python, self.what, self.actions, args.task, self.seed, folder / "out"
            )
        else:
            folder = args.out / f"locfac-{self.actions}-seed{self.seed}"
            argv = locfac_command(args.task, self.actions, self.seed, folder / "out", args.locfac_arg)
        return Job(folder.name, tuple(argv), folder)


def show(o: Outcome, target: float) -> str:
    to_target = f"{o.wall_s_to_target:.0f} s" if o.wall_s_to_target is not None else "not reached"
    return (
        f"{o.side:9s} {o.algorithm:9s} {o.actions:10s} seed {o.seed}: {o.env_steps:>8,} env steps "
        f"({o.steps_per_s:.0f}/s), "
        f"best {o.best:6.3f}, last {o.last:6.3f} per agent, {o.tests} tests, to {target}: {to_target}"
    )


def summary(outcomes: list[Outcome], target: float) -> list[str]:
    lines = []
    for key in dict.fromkeys((o.side, o.algorithm, o.actions) for o in outcomes):
        group = [o for o in outcomes if (o.side, o.algorithm, o.actions) == key]
        reached = [o.wall_s_to_target for o in group if o.wall_s_to_target is not None]
        # a run that never reached the target counts as slower than any that did
        times = sorted(reached) + [float("inf")] * (len(group) - len(reached))
        median_time = statistics.median(times) if times else float("inf")
        lines.append(
            f"{' '.join(key)}: best per agent {', '.join(f'{o.best:.3f}' for o in group)} "
            f"(median {statistics.median(o.best for o in group):.3f}); last median "
            f"{statistics.median(o.last for o in group):.3f}; env steps median "
            f"{statistics.median(o.env_steps for o in group):,.0f}; reached {target} on "
            f"{len(reached)} of {len(group)}, median wall time "
            f"{'not reached' if median_time == float('inf') else f'{median_time:.0f} s'}"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--benchmarl-python", required=True, help="the interpreter of BenchMARL's own venv")
    parser.add_argument(
        "--runs",
        nargs="+",
        default=["benchmarl:mappo", "locfac:continuous", "locfac:discrete"],
        help="benchmarl:ALG[:ACTIONS] or locfac:continuous / locfac:discrete, each run on every seed",
    )
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--seconds", type=float, default=540.0)
    parser.add_argument("--parallel", type=int, default=2, help="runs at a time (one thread each)")
    parser.add_argument("--task", choices=sorted(TASKS), default="vmas/navigation")
    parser.add_argument("--target", type=float, help="return per agent to time (default: the task's)")
    parser.add_argument("--locfac-arg", action="append", default=[], help="appended to locfac train")
    parser.add_argument("--out", type=Path, required=True, help="a folder that does not exist yet")
    args = parser.parse_args()
    if args.target is None:
        args.target = TASKS[args.task].target
    try:
        runs = [Run.parse(kind, seed) for seed in args.seeds for kind in args.runs]
    except ValueError as error:
        parser.error(str(error))
    args.out.mkdir(parents=True)
    jobs = [run.job(args) for run in runs]
    run_queue(jobs, args.parallel, args.seconds)
    outcomes = []
    for run, job in zip(runs, jobs):
        out = job.folder / "out"
        if run.side == "benchmarl":
            o = outcome("benchmarl", run.what, run.actions, run.seed, benchmarl_points(out), args.target)
        else:
            alg = yaml.safe_load((out / "config.yaml").read_text())["alg"]
            points = locfac_points(out, TASKS[args.task])
            o = outcome("locfac", alg, run.actions, run.seed, points, args.target)
        outcomes.append(o)
        print(show(o, args.target), flush=True)
    (args.out / "outcomes.json").write_text(json.dumps([asdict(o) for o in outcomes], indent=1))
    print("\n".join(summary(outcomes, args.target)))


if __name__ == "__main__":
    main()
