"""The deterministic actor-critic learner on continuous actions: gradients, determinism,
kill-then-resume, evaluation and a return reached."""

import csv
import signal
import subprocess
import sys
import time

import pytest
import torch

from locfacmac.checkpoint import load_checkpoint
from locfacmac.envs import make_env
from locfacmac.envs.rollout import run_policy
from locfacmac.evaluation import evaluate
from locfacmac.learners import DeterministicActorCriticLearner
from locfacmac.learners.common import Steps
from locfacmac.metrics_log import TIMING_COLUMNS
from locfacmac.networks import agent_rows
from locfacmac.train_config import resolve_train_config
from locfacmac.training import build_run, train
from tests.test_training import SUBPROCESS_ENV, start_until_checkpoint

CARTS = {"n_agents": 4, "actions": "continuous", "episode_limit": 40}
CLI = [
    sys.executable, "-m", "studies.cli", "train", "--env", "multi_cartpole",
    "--env-arg", "n_agents=3", "--env-arg", 'actions="continuous"', "--env-arg", "episode_limit=40",
    "--alg", "locfacmac", "--steps", "2400", "--num-envs", "8", "--quiet",
    "--set", "batch_size=16", "--set", "log_interval=300", "--set", "checkpoint_interval=100",
    "--set", "test_episodes=4", "--set", "buffer_episodes=64", "--set", "chunk_len=0",
    "--set", 'agent_net="gru"', "--set", "share_params=false", "--set", "updates_per_iteration=4",
    "--set", "policy_delay=3",  # a resumed run must step its actors on the same updates
]  # fmt: skip


def metrics(path):
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in csv.DictReader(open(path))]


def test_facmac_and_locfacmac_take_the_deterministic_learner_on_continuous_actions():
    for alg in ("facmac", "locfacmac"):
        run = build_run(resolve_train_config(dict(env="bcn", env_args={"actions": "continuous"}, alg=alg)))
        assert isinstance(run.learner, DeterministicActorCriticLearner)
        assert run.learner.inputs.continuous and run.learner.inputs.n_actions == 2


def test_an_actors_gradient_flows_only_through_the_mixers_of_blocks_that_hold_it():
    config = resolve_train_config(
        dict(env="multi_cartpole", env_args=CARTS, alg="locfacmac", partition="singletons", kappa=1,
             num_envs=4, batch_size=4, share_params=False, agent_net="gru")
    )  # fmt: skip
    run = build_run(config)
    learner = run.learner
    from locfacmac.buffer import collect_episodes

    run.buffer.insert(collect_episodes(run.env, lambda obs, s, t: run.env.random_actions(run.generator)))
    batch = run.buffer.sample(4, run.generator)
    steps = Steps.of(batch.mask)
    inputs = learner.inputs.episodes(batch.obs, batch.actions)
    obs = steps.rows(learner.critic_inputs(batch, inputs), steps.taken)
    state = steps.rows(learner.inputs.episode_states(batch.state, batch.start), steps.taken)
    out = agent_rows(learner.policy, inputs, batch.input_lengths, steps.taken)  # [V, N, 1]
    actions = learner.actor_actions(out, run.generator)
    q_blocks = learner.mixer(learner.critic(obs, actions), state)  # [V, K]
    neighbourhoods = [{0, 1}, {0, 1, 2}, {1, 2, 3}, {2, 3}]  # the line, kappa 1
    assert [set(n) for n in run.task.neighbourhoods] == neighbourhoods
    for k, inside in enumerate(neighbourhoods):
        (grad,) = torch.autograd.grad(q_blocks[:, k].sum(), out, retain_graph=True)
        reached = {i for i in range(4) if grad[:, i].abs().sum() > 0}
        assert reached == inside, f"block {k}: gradient reached {reached}, neighbourhood {inside}"


def test_same_seed_same_metrics_and_a_killed_run_resumes_to_the_uninterrupted_result(tmp_path):
    for name in ("a", "b"):
        subprocess.run([*CLI, "--out", str(tmp_path / name)], env=SUBPROCESS_ENV, check=True)
    assert metrics(tmp_path / "a/metrics.csv") == metrics(tmp_path / "b/metrics.csv")
    proc = start_until_checkpoint(
        [*CLI, "--out", str(tmp_path / "cut")], tmp_path / "cut", stderr=subprocess.DEVNULL
    )
    time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (tmp_path / "cut/final.pt").exists(), "the run finished before it was killed; make it longer"
    assert 0 < load_checkpoint(tmp_path / "cut/checkpoint.pt")["progress"]["t_env"] < 2400
    subprocess.run([*CLI, "--out", str(tmp_path / "cut"), "--resume"], env=SUBPROCESS_ENV, check=True)
    assert metrics(tmp_path / "cut/metrics.csv") == metrics(tmp_path / "a/metrics.csv")
    whole = torch.load(tmp_path / "a/final.pt", weights_only=True)["learner"]["policy"]
    cut = torch.load(tmp_path / "cut/final.pt", weights_only=True)["learner"]["policy"]
    assert all(torch.equal(whole[k], cut[k]) for k in whole)
    greedy = evaluate(tmp_path / "a/final.pt", episodes=4, seed=1)
    assert 0 < greedy.mean <= 3 * 40  # three carts, 40 steps


def test_two_continuous_cart_poles_triple_the_random_return(tmp_path):
    env_args = {"n_agents": 2, "actions": "continuous"}
    config = resolve_train_config(
        dict(env="multi_cartpole", env_args=env_args, alg="locfacmac", steps=15_000,
             log_interval=5_000, checkpoint_interval=15_000)
    )  # fmt: skip
    train(config, tmp_path, show_progress=False)
    reached = evaluate(tmp_path / "best.pt", episodes=64, seed=3).mean
    baseline = run_policy(make_env("multi_cartpole", num_envs=256, seed=7, **env_args), 400).mean_return
    assert reached >= 3 * baseline, f"greedy return {reached:.1f}, random {baseline:.1f}"


def test_the_value_learners_refuse_continuous_actions_in_one_line(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "studies.cli", "train", "--env", "bcn", "--env-arg", 'actions="continuous"',
         "--alg", "lomaq", "--out", str(tmp_path / "run")],
        env=SUBPROCESS_ENV, capture_output=True, text=True,
    )  # fmt: skip
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "error: train: lomaq takes the argmax over a finite set of actions, but bcn here has continuous "
        "actions (continuous, 2 per agent in [-1, 1]): use facmac or locfacmac, or actions='discrete'"
    ]
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("bad", ["noise_start=1.5", "noise_clip=-0.1", "target_noise=-1"])
def test_bad_noise_settings_are_one_line(tmp_path, bad):
    result = subprocess.run(
        [*CLI, "--set", bad, "--out", str(tmp_path / "run")],
        env=SUBPROCESS_ENV,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert bad.split("=")[0] in result.stderr
