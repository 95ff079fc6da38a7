"""One training run, read top to bottom: collect B episodes, store them, update, log, checkpoint.

``train(config, out)`` writes into ``out``: ``config.yaml`` (the resolved config),
``metrics.csv`` (one row per ``log_interval`` env steps, each with a greedy test),
``checkpoint.pt`` (everything needed to continue: networks, optimisers, buffer, random
generators, counters) every ``checkpoint_interval`` env steps, ``final.pt`` (the last
weights) and ``best.pt`` (the weights of the best greedy test so far, with its step and
return: learners can swing between tests, and the last weights need not be the best).
``resume=True`` continues from ``checkpoint.pt``; the run then ends exactly where an
uninterrupted one would, because every source of randomness is in the checkpoint and
checkpoints are only taken between iterations.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
import yaml

from groundwork import stopping
from groundwork.errors import EnvFailed, Fault, InvalidInput, TrainingDiverged
from groundwork.files import writable_dir, write_text
from groundwork.locks import exclusive_folder
from groundwork.progress import progress_bar
from groundwork.tables import read_rows
from locfacmac.acting import AgentActor, exploration_at
from locfacmac.algorithms import algorithm
from locfacmac.buffer import EpisodeBatch, EpisodeBuffer, collect_episodes
from locfacmac.checkpoint import load_checkpoint, save_checkpoint
from locfacmac.envs import make_env
from locfacmac.envs.base import VecEnv
from locfacmac.envs.reference import reference_return
from locfacmac.learners import (
    CONTINUOUS_LEARNERS,
    Learner,
    TaskSpec,
    build_learner,
    learner_state,
    load_learner_state,
)
from locfacmac.metrics_log import MetricsLog
from locfacmac.partition_spec import resolve_graph, resolve_partition
from locfacmac.run_logs import RunLogs
from locfacmac.train_config import TrainConfig, train_config_from_dict
from partitioning import Partition

FAILED = "FAILED"  # the note a run that diverged leaves in its folder
LOSS_COLUMNS = ("critic_loss", "actor_loss", "q_mean")


@dataclass
class Run:
    """The objects of one run; ``build_run`` makes them from a config."""

    config: TrainConfig
    env: VecEnv  # num_envs copies, autoreset disabled: whole episodes side by side
    test_env: VecEnv  # test_episodes copies for greedy evaluation
    partition: Partition
    task: TaskSpec
    learner: Learner
    buffer: EpisodeBuffer | None  # None for an on-policy learner: each rollout is learned from once
    generator: torch.Generator  # exploration, replay sampling and Gumbel noise
    reference: float | None  # the env's reference policy's mean return (None: it has none)


@dataclass
class Progress:
    """Counters and the running log window; all of it goes into the checkpoint."""

    t_env: int = 0
    episodes: int = 0
    updates: int = 0
    rows: int = 0
    tests: int = 0
    wall_s: float = 0.0
    next_log: int = 0
    next_checkpoint: int = 0
    finished: bool = False
    update_credit: float = 0.0  # fractional updates owed under updates_per_kstep
    best_test: float = float("-inf")  # the best greedy test so far: the one best.pt holds
    window: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class TrainResult:
    out: Path
    t_env: int
    episodes: int
    updates: int
    test_return_mean: float
    wall_s: float


def task_spec(env: VecEnv, partition: Partition, neighbourhoods: tuple[tuple[int, ...], ...]) -> TaskSpec:
    return TaskSpec(
        env.n_agents,
        env.n_actions,
        env.obs_dim,
        env.state_dim,
        partition.blocks,
        neighbourhoods,
        env.episode_limit,
        env.action_dim,
        env.action_bound,
    )


def check_action_space(env: VecEnv, alg: str) -> None:
    """One line where ``alg`` cannot act in ``env``'s action space."""
    if env.continuous and algorithm(alg).learner not in CONTINUOUS_LEARNERS:
        raise InvalidInput(
            f"train: {alg} takes the argmax over a finite set of actions, but {env.name} here has "
            f"continuous actions ({env.action_text()}): use facmac or locfacmac, or actions='discrete'"
        )


def build_run(config: TrainConfig) -> Run:
    """Environments, partition, kappa-hop neighbourhoods, learner and buffer for ``config``."""
    torch.set_num_threads(config.threads)
    device = config.device
    env = make_env(
        config.env, config.num_envs, config.seed, device=device, autoreset_mode="disabled", **config.env_args
    )
    check_action_space(env, config.alg)
    test_env = make_env(
        config.env,
        config.test_episodes,
        config.seed,
        device=device,
        autoreset_mode="disabled",
        **config.env_args,
    )
    partition = resolve_partition(config.partition, env)
    graph = resolve_graph(config.graph, env, config.kappa, partition)
    task = task_spec(env, partition, partition.neighbourhoods(graph, config.kappa))
    torch.manual_seed(config.seed)  # network initialisation
    learner = build_learner(task, config)
    buffer = None if on_policy(learner) else EpisodeBuffer.for_env(env, config.buffer_episodes)
    generator = torch.Generator().manual_seed(config.seed)  # on the CPU: one random stream on any device
    found = reference_return(config.env, config.env_args)
    reference = found.mean if found is not None and found.mean > 0 else None
    return Run(config, env, test_env, partition, task, learner, buffer, generator, reference)


def on_policy(learner: Learner) -> bool:
    """Whether ``learner`` learns from each rollout once, as it collected it (PPO)."""
    return getattr(learner, "on_policy", False)


def metric_columns(n_blocks: int, reference: bool) -> list[str]:
    return [
        "t_env",
        "episodes",
        "updates",
        "wall_s",
        "return_mean",
        *(f"block_return_{k}" for k in range(n_blocks)),
        "test_return_mean",
        *(["test_fraction_of_reference"] if reference else []),
        *LOSS_COLUMNS,
        "epsilon",
        "env_steps_per_s",
    ]


def training_actor(run: Run) -> AgentActor:
    """The actor that collects ``run``'s episodes, exploring as its config says."""
    config = run.config
    block_of = torch.tensor(run.partition.block_of()) if config.exploration == "block" else None
    sample = run.learner.sample if on_policy(run.learner) else None
    return AgentActor(run.learner.policy, run.learner.inputs, config.noise_clip, block_of, sample)


def test_seed(config: TrainConfig, index: int) -> int:
    """A fresh, reproducible set of test episodes for the ``index``-th test."""
    return 1_000_003 * (index + 1) + config.seed


def greedy_returns(actor: AgentActor, env: VecEnv, seed: int) -> torch.Tensor:
    """Global returns ``[B]`` of one greedy episode in each of ``env``'s copies."""
    actor.reset(env.num_envs)
    batch = collect_episodes(env, lambda obs, state, t: actor(obs), seed=seed)
    return batch.rewards.sum((1, 2))


# what a finished run reports beside its settings (TensorBoard hparams, the W&B summary)
FINAL_METRICS = ("test_return_mean", "test_fraction_of_reference", "return_mean")


def train(
    config: TrainConfig, out: str | Path, resume: bool = False, show_progress: bool = True
) -> TrainResult:
    """Train ``config.alg`` over ``config.partition`` for ``config.steps`` env steps into ``out``.

    ``out`` is this process's alone while it trains (``groundwork.locks``).  A signal
    that :mod:`groundwork.stopping` routes stops the run after the iteration under way,
    with a checkpoint written (``stopping.Stopped``).  A fault of the disk or of the env
    (:class:`Fault`) says where the last complete checkpoint is."""
    out = Path(out)
    with exclusive_folder(out), stopping.safe_points():
        return train_in(config, out, resume, show_progress)


def train_in(config: TrainConfig, out: Path, resume: bool, show_progress: bool) -> TrainResult:
    checkpoint_path, final_path, best_path = out / "checkpoint.pt", out / "final.pt", out / "best.pt"
    saved = prepare_output(config, out, resume)
    run = build_run(config)
    columns = metric_columns(len(run.partition), run.reference is not None)
    log = MetricsLog(out / "metrics.csv", columns)
    state = Progress(next_log=config.log_interval, next_checkpoint=config.checkpoint_interval)
    checkpointed = None  # the t_env of the last complete checkpoint.pt
    if saved is not None:
        state = restore(run, saved)
        checkpointed = state.t_env
        log.start(keep_rows=state.rows)
        state.finished = state.t_env >= config.steps  # a longer --steps continues a finished run
    else:
        log.start()
        write_text(out / "config.yaml", yaml.safe_dump(config.to_dict(), sort_keys=False))
        reset_window(state)
    logs = RunLogs(out, config.logger, config.to_dict(), log.read())
    actor = training_actor(run)
    started = time.perf_counter() - state.wall_s
    bar = progress_bar(config.steps, f"train {config.alg} on {config.env}", show_progress, unit="step")
    bar.update(min(state.t_env, config.steps))

    def save() -> None:
        nonlocal checkpointed
        logs.flush()
        save_checkpoint(checkpoint_path, snapshot(run, state))
        checkpointed = state.t_env

    try:
        while state.t_env < config.steps:
            epsilon = exploration_at(config, run.env.continuous, state.t_env)
            actor.reset(config.num_envs)
            batch = collect_episodes(run.env, lambda obs, s, t, e=epsilon: actor(obs, e, run.generator))
            steps = int(batch.mask.sum())
            state.t_env += steps
            state.episodes += batch.size
            add_episodes(state.window, batch, run.learner.member)
            if run.buffer is None:
                add_losses(state.window, run.learner.update(batch, run.generator))
                state.updates += run.learner.gradient_steps
            else:
                run.buffer.insert(batch)
                if len(run.buffer) >= learn_start(config):
                    for _ in range(updates_due(config, state, steps)):
                        add_losses(state.window, update(run, state))
            bar.update(min(state.t_env, config.steps) - bar.n)
            state.wall_s = time.perf_counter() - started
            if state.t_env >= state.next_log or state.t_env >= config.steps:
                row = log_row(run, state, actor, epsilon)
                log.append(row)
                state.rows = log.rows
                logs.row(row)
                if row["test_return_mean"] > state.best_test:
                    state.best_test = row["test_return_mean"]
                    save_checkpoint(best_path, best_policy(run, state))
                if state.t_env >= config.steps:
                    logs.finished({k: row[k] for k in FINAL_METRICS if row.get(k) is not None})
                bar.set_postfix(
                    ret=f"{row['return_mean']:.3g}",
                    test=f"{row['test_return_mean']:.3g}",
                    sps=f"{row['env_steps_per_s']:,.0f}",
                )
                while state.next_log <= state.t_env:
                    state.next_log += config.log_interval
                reset_window(state)
            if state.t_env >= config.steps:
                state.finished = True
            if state.t_env >= state.next_checkpoint or state.finished:
                save()
                while state.next_checkpoint <= state.t_env:
                    state.next_checkpoint += config.checkpoint_interval
            if stopping.requested() is not None and not state.finished:
                if checkpointed != state.t_env:
                    save()
                stopping.stop_if_requested(f"a checkpoint at t_env {state.t_env:,} in {checkpoint_path}")
        save_checkpoint(final_path, trained_policy(run))
    except TrainingDiverged as error:
        where = (
            f"the last good checkpoint is {checkpoint_path}"
            if checkpoint_path.is_file()
            else "no checkpoint had been written yet"
        )
        message = f"training diverged at t_env {state.t_env}: {error}; {where}"
        write_text(out / FAILED, message + "\n")  # says why this folder holds no result
        raise TrainingDiverged(message) from None
    except Fault as error:
        where = (
            f"the last complete checkpoint is at t_env {checkpointed:,} ({checkpoint_path})"
            if checkpointed is not None
            else "no checkpoint was complete yet"
        )
        at = f" after t_env {state.t_env:,}" if isinstance(error, EnvFailed) else ""
        error.args = (f"{error}{at}; {where}",)
        raise
    finally:
        bar.close()
        try:
            logs.close()
        except Fault:
            if sys.exc_info()[0] is None:
                raise  # else the error under way says more than a second write refused
    return result(out, state)


def prepare_output(config: TrainConfig, out: Path, resume: bool) -> dict[str, Any] | None:
    """Check ``out`` fits the request; the checkpoint to resume from, if any."""
    writable_dir(out, "--out")
    existing = [n for n in ("metrics.csv", "checkpoint.pt", "final.pt", "best.pt") if (out / n).exists()]
    if resume and (out / FAILED).is_file():
        raise InvalidInput(
            f"{out} holds a failed run ({(out / FAILED).read_text().strip()}); resuming would fail the same "
            "way: change the settings and start in another --out"
        )
    if not resume:
        if existing:
            raise InvalidInput(
                f"{out} already holds a run ({', '.join(existing)}); pass --resume to continue "
                "it or choose another --out"
            )
        return None
    if not (out / "checkpoint.pt").is_file():
        return None  # killed before its first checkpoint: start again
    saved = load_checkpoint(out / "checkpoint.pt")
    before = dataclasses.replace(
        train_config_from_dict(saved["config"], str(out / "checkpoint.pt")),
        steps=config.steps,
        logger=config.logger,  # where rows go besides metrics.csv does not change the run
    )
    for f in dataclasses.fields(config):
        if getattr(before, f.name) != getattr(config, f.name):
            raise InvalidInput(
                f"--resume: the run in {out} has {f.name}={before.to_dict()[f.name]!r}, not "
                f"{config.to_dict()[f.name]!r}; resume with the settings it was started with"
            )
    return saved


def updates_due(config: TrainConfig, state: Progress, steps: int) -> int:
    """Updates after an iteration of ``steps`` env steps: ``updates_per_iteration``, or with
    ``updates_per_kstep`` as many as keep ``updates / t_env`` at that ratio (a carried credit)."""
    if not config.updates_per_kstep:
        return config.updates_per_iteration
    state.update_credit += steps * config.updates_per_kstep / 1000.0
    due = int(state.update_credit)
    state.update_credit -= due
    return due


def learn_start(config: TrainConfig) -> int:
    """Episodes the buffer holds before updates begin."""
    if config.learn_start_episodes:
        return config.learn_start_episodes
    return config.num_envs if config.chunk_len else config.batch_size


def update(run: Run, state: Progress) -> dict[str, float]:
    c = run.config
    if c.chunk_len:
        batch = run.buffer.sample_chunks(c.batch_size, c.chunk_len, c.burn_in, run.generator)
    else:
        batch = run.buffer.sample(c.batch_size, run.generator)
    losses = run.learner.update(batch, run.generator)
    state.updates += 1
    return losses


def reset_window(state: Progress) -> None:
    state.window = {
        "episodes": 0,
        "return": 0.0,
        "blocks": None,
        "losses": {},
        "t_env": state.t_env,
        "wall_s": state.wall_s,
    }


def add_episodes(window: dict[str, Any], batch: EpisodeBatch, member: torch.Tensor) -> None:
    per_block = (batch.rewards.sum(1) @ member).sum(0)  # [K] summed over the batch's episodes
    window["episodes"] += batch.size
    window["return"] += float(per_block.sum())
    blocks = per_block.tolist()
    window["blocks"] = (
        blocks if window["blocks"] is None else [a + b for a, b in zip(window["blocks"], blocks)]
    )


def add_losses(window: dict[str, Any], losses: dict[str, float]) -> None:
    for key, value in losses.items():
        total, count = window["losses"].get(key, (0.0, 0))
        window["losses"][key] = (total + value, count + 1)


def log_row(run: Run, state: Progress, actor: AgentActor, epsilon: float) -> dict[str, Any]:
    w = state.window
    n = max(w["episodes"], 1)
    test = greedy_returns(actor, run.test_env, test_seed(run.config, state.tests))
    state.tests += 1
    elapsed = state.wall_s - w["wall_s"]
    row: dict[str, Any] = {
        "t_env": state.t_env,
        "episodes": state.episodes,
        "updates": state.updates,
        "wall_s": round(state.wall_s, 3),
        "return_mean": w["return"] / n,
        "test_return_mean": float(test.mean()),
        "test_fraction_of_reference": float(test.mean()) / run.reference if run.reference else None,
        "epsilon": None if on_policy(run.learner) else epsilon,  # it samples its policy: no epsilon
        "env_steps_per_s": round((state.t_env - w["t_env"]) / max(elapsed, 1e-9), 1),
    }
    for k, total in enumerate(w["blocks"] or []):
        row[f"block_return_{k}"] = total / n
    for key, (total, count) in w["losses"].items():
        row[key] = total / count
    return row


def snapshot(run: Run, state: Progress) -> dict[str, Any]:
    """Everything a resumed run needs to continue exactly."""
    return {
        **trained_policy(run),
        "learner": learner_state(run.learner),
        "progress": dataclasses.asdict(state),
        "buffer": None if run.buffer is None else run.buffer.state_dict(),
        "generator": run.generator.get_state(),
        "env_generator": run.env.generator.get_state(),
    }


def trained_policy(run: Run) -> dict[str, Any]:
    """What evaluation and rendering need: the config, the task and the network weights."""
    return {
        "config": run.config.to_dict(),
        "task": dataclasses.asdict(run.task),
        "learner": {name: m.state_dict() for name, m in run.learner.modules().items()},
    }


def best_policy(run: Run, state: Progress) -> dict[str, Any]:
    """``trained_policy`` at the best greedy test so far, with when and how well it scored."""
    return {**trained_policy(run), "best": {"t_env": state.t_env, "test_return_mean": state.best_test}}


def restore(run: Run, saved: dict[str, Any]) -> Progress:
    load_learner_state(run.learner, saved["learner"])
    if run.buffer is not None:
        run.buffer.load_state_dict(saved["buffer"])
    run.generator.set_state(saved["generator"])
    run.env.generator.set_state(saved["env_generator"])
    return Progress(**saved["progress"])


def result(out: Path, state: Progress) -> TrainResult:
    rows = read_rows(out / "metrics.csv")
    last = rows[-1]["test_return_mean"] if rows else None
    return TrainResult(
        out,
        state.t_env,
        state.episodes,
        state.updates,
        float("nan") if last is None else float(last),
        state.wall_s,
    )
