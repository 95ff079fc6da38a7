"""The training run: outputs, determinism, kill-then-resume, divergence and bad input."""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from locfacmac.checkpoint import load_checkpoint
from locfacmac.metrics_log import TIMING_COLUMNS
from studies.cli import main

SMALL = [
    "--env",
    "hallway",
    "--env-arg",
    "groups=[[0,1],[2,3,4]]",
    "--env-arg",
    "chain_length=3",
    "--env-arg",
    "episode_limit=12",
]
QUICK = [
    "--set",
    "batch_size=8",
    "--set",
    "log_interval=150",
    "--set",
    "checkpoint_interval=100",
    "--set",
    "test_episodes=4",
    "--set",
    "buffer_episodes=64",
    "--set",
    "epsilon_anneal_steps=500",
]


def train_cli(out, *extra, steps=600, alg="locfacmac"):
    main(
        [
            "train",
            *SMALL,
            "--alg",
            alg,
            "--steps",
            str(steps),
            "--num-envs",
            "8",
            "--quiet",
            "--out",
            str(out),
            *QUICK,
            *extra,
        ]
    )


def metrics_without_timing(path):
    rows = list(csv.DictReader(open(path)))
    return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in rows]


SUBPROCESS_ENV = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])}


def start_until_checkpoint(argv, out, **popen):
    """Start ``argv`` in its own process and return it once ``out/checkpoint.pt`` exists."""
    proc = subprocess.Popen(argv, env=SUBPROCESS_ENV, stdout=subprocess.DEVNULL, **popen)
    deadline = time.time() + 120
    while not (out / "checkpoint.pt").exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    return proc


def board_scalars(out, tag):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(out / "tensorboard"), purge_orphaned_data=True).Reload()
    return [(e.step, round(e.value, 4)) for e in events.Scalars(tag)]


def csv_scalars(out, column):
    return [(int(r["t_env"]), round(float(r[column]), 4)) for r in csv.DictReader(open(out / "metrics.csv"))]


def run_error(capsys, argv):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and len(err.splitlines()) == 1
    return err


def test_train_writes_config_metrics_checkpoint_and_final(tmp_path, capsys):
    train_cli(tmp_path / "run")
    files = {p.name for p in (tmp_path / "run").iterdir()}
    assert {"config.yaml", "metrics.csv", "checkpoint.pt", "final.pt", "best.pt"} <= files
    assert not [f for f in files if f.endswith(".tmp")]
    header = (tmp_path / "run/metrics.csv").read_text().splitlines()[0].split(",")
    for column in (
        "t_env",
        "wall_s",
        "return_mean",
        "block_return_0",
        "block_return_1",
        "test_return_mean",
        "critic_loss",
        "actor_loss",
        "env_steps_per_s",
    ):
        assert column in header
    rows = list(csv.DictReader(open(tmp_path / "run/metrics.csv")))
    assert int(rows[-1]["t_env"]) >= 600 and len(rows) >= 4
    for row in rows:  # the block returns split the global return exactly
        total = float(row["block_return_0"]) + float(row["block_return_1"])
        assert abs(total - float(row["return_mean"])) < 1e-6
    import yaml

    config = yaml.safe_load(open(tmp_path / "run/config.yaml"))
    assert config["partition"] == "groups" and config["batch_size"] == 8 and config["critic_lr"] == 0.003
    assert "wrote" in capsys.readouterr().out


def test_best_pt_holds_the_weights_of_the_best_greedy_test(tmp_path):
    from locfacmac.evaluation import load_policy
    from locfacmac.training import greedy_returns, test_seed

    # two carts: their greedy tests differ from one test to the next, the hallway's stay at 0
    carts = ["--env", "multi_cartpole", "--env-arg", "n_agents=2", "--env-arg", "episode_limit=40"]
    main(
        [
            "train",
            *carts,
            "--steps",
            "1600",
            "--seed",
            "0",
            "--num-envs",
            "8",
            "--quiet",
            "--out",
            str(tmp_path / "run"),
            *QUICK,
        ]
    )
    rows = list(csv.DictReader(open(tmp_path / "run/metrics.csv")))
    tests = [float(r["test_return_mean"]) for r in rows]
    index = tests.index(max(tests))  # the first test to reach the best return
    assert index < len(tests) - 1, (
        "the last test was the best; the check below would not tell best.pt from final.pt"
    )
    best = load_checkpoint(tmp_path / "run/best.pt")["best"]
    assert best == {"t_env": int(rows[index]["t_env"]), "test_return_mean": max(tests)}
    policy = load_policy(tmp_path / "run/best.pt")
    env = policy.make_env(4, seed=policy.config.seed)  # test_episodes=4, as in QUICK
    replayed = greedy_returns(policy.actor, env, test_seed(policy.config, index))
    assert float(replayed.mean()) == pytest.approx(max(tests))


@pytest.mark.parametrize("alg", ["locfacmac", "locppo"])
def test_same_seed_same_metrics_and_another_seed_differs(tmp_path, alg):
    train_cli(tmp_path / "a", alg=alg)
    train_cli(tmp_path / "b", alg=alg)
    train_cli(tmp_path / "c", "--seed", "1", alg=alg)
    a, b, c = (metrics_without_timing(tmp_path / n / "metrics.csv") for n in "abc")
    assert a == b
    assert a != c


@pytest.mark.parametrize("alg", ["lomaq", "locfacmac"])
def test_mixers_reading_their_neighbourhoods_train_and_differ_from_those_reading_the_state(tmp_path, alg):
    train_cli(tmp_path / "a", "--set", 'mixer_reads="neighbourhood"', alg=alg)
    train_cli(tmp_path / "b", "--set", 'mixer_reads="neighbourhood"', alg=alg)
    train_cli(tmp_path / "c", alg=alg)
    a, b, c = (metrics_without_timing(tmp_path / n / "metrics.csv") for n in "abc")
    assert a == b and a != c
    assert all(math.isfinite(float(row["critic_loss"])) for row in a if row["critic_loss"])


@pytest.mark.parametrize("alg", ["locfacmac", "locppo"])
def test_a_killed_run_resumes_to_the_uninterrupted_result(tmp_path, alg):
    train_cli(tmp_path / "whole", steps=2400, alg=alg)
    argv = [
        sys.executable,
        "-m",
        "studies.cli",
        "train",
        *SMALL,
        "--alg",
        alg,
        "--steps",
        "2400",
        "--num-envs",
        "8",
        "--quiet",
        "--out",
        str(tmp_path / "cut"),
        *QUICK,
    ]
    proc = start_until_checkpoint(argv, tmp_path / "cut", stderr=subprocess.DEVNULL)
    time.sleep(0.2)  # somewhere past the first checkpoint, not at a clean boundary
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (tmp_path / "cut/final.pt").exists(), "the run finished before it was killed; make it longer"
    killed_at = load_checkpoint(tmp_path / "cut/checkpoint.pt")["progress"]["t_env"]
    assert 0 < killed_at < 2400
    subprocess.run([*argv, "--resume"], env=SUBPROCESS_ENV, check=True, capture_output=True)
    whole = metrics_without_timing(tmp_path / "whole/metrics.csv")
    assert metrics_without_timing(tmp_path / "cut/metrics.csv") == whole
    assert board_scalars(tmp_path / "cut", "return_mean") == csv_scalars(tmp_path / "cut", "return_mean")
    w = torch.load(tmp_path / "whole/final.pt", weights_only=True)["learner"]["policy"]
    c = torch.load(tmp_path / "cut/final.pt", weights_only=True)["learner"]["policy"]
    assert all(torch.equal(w[k], c[k]) for k in w)
    w, c = (load_checkpoint(tmp_path / n / "best.pt") for n in ("whole", "cut"))
    assert w["best"] == c["best"]
    assert all(
        torch.equal(w["learner"]["policy"][k], c["learner"]["policy"][k]) for k in w["learner"]["policy"]
    )


def ignore_sigint() -> None:
    """As a background job of a non-interactive shell starts: SIGINT ignored."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.parametrize("started", [None, ignore_sigint], ids=["default", "sigint-ignored-at-start"])
def test_ctrl_c_ends_with_one_line_and_exit_130_and_the_run_resumes(tmp_path, started):
    argv = [
        sys.executable,
        "-m",
        "studies.cli",
        "train",
        *SMALL,
        "--alg",
        "qmix",
        "--steps",
        "100000",
        "--num-envs",
        "8",
        "--quiet",
        "--out",
        str(tmp_path / "run"),
        *QUICK,
    ]
    proc = start_until_checkpoint(
        argv, tmp_path / "run", stderr=subprocess.PIPE, text=True, preexec_fn=started
    )
    proc.send_signal(signal.SIGINT)
    try:  # a lost signal would train on for minutes: fail fast instead
        code = proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail("SIGINT did not stop the run within 60 s")
    err = proc.stderr.read().strip()
    assert code == 130
    at = load_checkpoint(tmp_path / "run/checkpoint.pt")["progress"]["t_env"]
    assert err == (  # stopped at the next safe point, with a checkpoint written there
        f"interrupted: wrote a checkpoint at t_env {at:,} in {tmp_path / 'run/checkpoint.pt'}; the same "
        "command with --resume continues from it"
    )
    main(
        [
            "train",
            *SMALL,
            "--alg",
            "qmix",
            "--steps",
            str(at + 300),
            "--num-envs",
            "8",
            "--quiet",
            "--out",
            str(tmp_path / "run"),
            *QUICK,
            "--resume",
        ]
    )
    assert (tmp_path / "run/final.pt").exists()


def test_resume_of_a_finished_run_changes_nothing_and_other_settings_are_refused(tmp_path, capsys):
    train_cli(tmp_path / "run")
    before = (tmp_path / "run/metrics.csv").read_text()
    train_cli(tmp_path / "run", "--resume")
    assert (tmp_path / "run/metrics.csv").read_text() == before
    err = run_error(
        capsys,
        [
            "train",
            *SMALL,
            "--alg",
            "lomaq",
            "--steps",
            "600",
            "--out",
            str(tmp_path / "run"),
            *QUICK,
            "--resume",
        ],
    )
    assert "alg='locfacmac', not 'lomaq'" in err
    err = run_error(capsys, ["train", *SMALL, "--out", str(tmp_path / "run")])
    assert "already holds a run" in err and "--resume" in err


def test_a_diverging_run_stops_with_exit_2_and_keeps_its_last_good_checkpoint(tmp_path, capsys):
    err = run_error(
        capsys,
        [
            "train",
            *SMALL,
            "--alg",
            "qmix",
            "--steps",
            "5000",
            "--num-envs",
            "8",
            "--quiet",
            "--out",
            str(tmp_path / "run"),
            *QUICK,
            "--set",
            "checkpoint_interval=20",
            "--set",
            "learn_start_episodes=16",  # a checkpoint is written before the first update
            "--set",
            "critic_lr=1e30",
        ],
    )
    assert err.startswith("error: training diverged at t_env") and "last good checkpoint" in err
    saved = load_checkpoint(tmp_path / "run/checkpoint.pt")
    for weights in saved["learner"]["policy"].values():
        assert torch.isfinite(weights).all()
    assert not (tmp_path / "run/final.pt").exists()


def test_tensorboard_events_match_metrics_csv_also_after_a_continued_run(tmp_path):
    train_cli(tmp_path / "run")
    first = csv_scalars(tmp_path / "run", "return_mean")
    assert board_scalars(tmp_path / "run", "return_mean") == first
    # the last row of the finished run sits at the step the continuation restarts from
    train_cli(tmp_path / "run", "--resume", steps=900)
    for column in ("return_mean", "test_return_mean", "critic_loss", "block_return_1"):
        assert board_scalars(tmp_path / "run", column) == csv_scalars(tmp_path / "run", column)
    assert csv_scalars(tmp_path / "run", "return_mean")[: len(first)] == first


def test_a_finished_run_gives_tensorboard_its_settings_and_final_return_as_hparams(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    train_cli(tmp_path / "run")
    events = EventAccumulator(str(tmp_path / "run" / "tensorboard")).Reload()
    assert events.PluginTagToContent("hparams")  # the hparams tab has this run
    (final,) = events.Scalars("final/test_return_mean")
    assert round(final.value, 4) == csv_scalars(tmp_path / "run", "test_return_mean")[-1][1]


def test_the_wandb_logger_runs_offline_with_no_network(tmp_path, monkeypatch):
    pytest.importorskip("wandb")
    monkeypatch.delenv("WANDB_MODE", raising=False)
    train_cli(tmp_path / "run", "--set", "logger=wandb")
    (offline,) = (tmp_path / "run" / "wandb").glob("offline-run-*")
    assert any(offline.glob("*.wandb"))  # the run's records, for `wandb sync` later


def test_the_wandb_logger_without_wandb_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "wandb", None)
    argv = [
        "train",
        *SMALL,
        "--steps",
        "300",
        "--quiet",
        "--out",
        str(tmp_path / "run"),
        "--set",
        "logger=wandb",
    ]
    assert "logger=wandb needs Weights & Biases: pip install wandb" in run_error(capsys, argv)


def test_a_run_killed_just_after_a_checkpoint_keeps_every_event_up_to_it(tmp_path):
    # the worst moment for buffered events: the checkpoint is on disk, nothing after it ran
    argv = [
        "train",
        *SMALL,
        "--alg",
        "qmix",
        "--steps",
        "900",
        "--num-envs",
        "8",
        "--quiet",
        "--out",
        str(tmp_path / "run"),
        *QUICK,
        "--set",
        "checkpoint_interval=450",
    ]
    die_after_first_save = (
        "import os, sys, locfacmac.training as T\n"
        "save = T.save_checkpoint\n"
        "def save_then_die(*a, **k):\n    save(*a, **k); os._exit(9)\n"
        "T.save_checkpoint = save_then_die\n"
        "from studies.cli import main\n"
        "main(sys.argv[1:])\n"
    )
    killed = subprocess.run(
        [sys.executable, "-c", die_after_first_save, *argv], env=SUBPROCESS_ENV, capture_output=True
    )
    assert killed.returncode == 9 and not (tmp_path / "run/final.pt").exists()
    main([*argv, "--resume"])
    assert len(csv_scalars(tmp_path / "run", "return_mean")) >= 6
    for column in ("return_mean", "critic_loss"):
        assert board_scalars(tmp_path / "run", column) == csv_scalars(tmp_path / "run", column)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--alg", "maddpg"], "unknown algorithm 'maddpg'; valid algorithms are iql, vdn, qmix"),
        (["--kappa", "-1"], "kappa must be a non-negative integer, got -1"),
        (["--partition", "single", "--alg", "iql"], "iql always uses the partition 'singletons'"),
        (["--set", "batch_sise=3"], "unknown setting 'batch_sise'; valid settings are"),
        (["--set", "gamma=1.5"], "gamma must be a number in [0, 1], got 1.5"),
        (["--partition", "quads"], "partition 'quads': expected one of single, singletons, groups, true"),
    ],
)
def test_bad_options_give_one_line_and_exit_2_and_write_nothing(tmp_path, capsys, extra, message):
    err = run_error(capsys, ["train", *SMALL, "--out", str(tmp_path / "run"), *extra])
    assert message in err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("blocks", "message"),
    [
        ([[0, 1], [1, 2, 3, 4]], "partition blocks overlap: agents [1]"),
        ([[0, 1], [2, 3]], "partition misses agents [4]"),
        ([[0, 1], [2, 3, 4, 7]], "partition names agents [7] that do not exist (agents are 0..4)"),
    ],
)
def test_bad_partitions_are_refused_by_name(tmp_path, capsys, blocks, message):
    spec = tmp_path / "p.json"
    spec.write_text(json.dumps({"blocks": blocks}))
    err = run_error(capsys, ["train", *SMALL, "--partition", str(spec), "--out", str(tmp_path / "run")])
    assert message in err and not (tmp_path / "run").exists()


def test_a_graph_whose_nodes_are_not_the_agents_is_refused(tmp_path, capsys):
    graph = tmp_path / "g.csv"
    graph.write_text("source,target\n0,1\n3,9\n")
    err = run_error(capsys, ["train", *SMALL, "--graph", str(graph), "--out", str(tmp_path / "run")])
    assert "graph nodes must be the agents 0..4: unknown nodes [9]" in err


def test_partition_from_a_partitions_json_candidate(tmp_path):
    spec = tmp_path / "partitions.json"
    spec.write_text(
        json.dumps(
            {
                "n_agents": 5,
                "kappa": 1,
                "candidates": [{"blocks": [[0, 1, 2, 3, 4]]}, {"blocks": [[0], [1, 2], [3, 4]]}],
            }
        )
    )
    train_cli(tmp_path / "run", "--partition", f"{spec}#1", "--alg", "lomaq", steps=200)
    task = load_checkpoint(tmp_path / "run/final.pt")["task"]
    assert [list(b) for b in task["blocks"]] == [[0], [1, 2], [3, 4]]
    # kappa 1 over the true (group) graph {0,1},{2,3,4}
    assert [list(h) for h in task["neighbourhoods"]] == [[0, 1], [0, 1, 2, 3, 4], [2, 3, 4]]


def test_evaluate_and_render_a_checkpoint(tmp_path, capsys):
    train_cli(tmp_path / "run", steps=300)
    capsys.readouterr()
    main(["evaluate", "--checkpoint", str(tmp_path / "run/final.pt"), "--episodes", "20"])
    out = capsys.readouterr().out
    assert out.startswith("greedy return over 20 episodes:") and "95% CI" in out
    main(
        [
            "envs",
            "render",
            "--checkpoint",
            str(tmp_path / "run/final.pt"),
            "--out",
            str(tmp_path / "p.gif"),
            "--frames",
            "5",
        ]
    )
    assert (tmp_path / "p.gif").read_bytes()[:6] == b"GIF89a"
    capsys.readouterr()
    err = run_error(capsys, ["evaluate", "--checkpoint", str(tmp_path / "run/config.yaml")])
    assert "not a readable checkpoint" in err


def test_config_file_then_options_then_set(tmp_path):
    (tmp_path / "c.yaml").write_text("alg: lomaq\nkappa: 0\nbatch_size: 4\nsteps: 100\n")
    train_cli(
        tmp_path / "run",
        "--config",
        str(tmp_path / "c.yaml"),
        "--kappa",
        "1",
        "--set",
        "batch_size=6",
        steps=200,
        alg="lomaq",
    )
    import yaml

    config = yaml.safe_load(open(tmp_path / "run/config.yaml"))
    assert (config["alg"], config["kappa"], config["batch_size"], config["steps"]) == ("lomaq", 1, 6, 200)
    assert config["target_update_rate"] == 0.01  # the value learner's default


def test_a_config_file_that_is_not_a_mapping_is_refused(tmp_path, capsys):
    (tmp_path / "c.yaml").write_text("- 1\n- 2\n")
    err = run_error(
        capsys, ["train", *SMALL, "--config", str(tmp_path / "c.yaml"), "--out", str(tmp_path / "r")]
    )
    assert "expected a mapping of config fields" in err
