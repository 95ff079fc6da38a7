"""The ``device`` setting: one code path for the CPU and a GPU.

No GPU is needed to check that path: with torch's default device set to ``meta``, any
tensor the code makes without naming its device lands on ``meta`` and the first operation
that mixes it with the run's own tensors fails.  So these tests run collection, the
buffer, every learner's update, evaluation and both discovery modes on the CPU under a
``meta`` default, and pass only if every tensor is made where its run lives.
"""

import pytest
import torch

from depgraph.discover_config import discover_config
from depgraph.discovery import discover
from locfacmac.acting import AgentActor
from locfacmac.buffer import collect_episodes
from locfacmac.train_config import resolve_train_config
from locfacmac.training import build_run, train, training_actor

SMALL = {"groups": [[0, 1], [2, 3, 4]], "chain_length": 3, "episode_limit": 12}


def small(alg, **overrides):
    return resolve_train_config(
        {
            "env": "hallway",
            "env_args": SMALL,
            "alg": alg,
            "steps": 200,
            "num_envs": 4,
            "batch_size": 4,
            "buffer_episodes": 16,
            "test_episodes": 4,
            **overrides,
        }
    )


@pytest.mark.parametrize("alg", ["qmix", "locfacmac", "iql"])
def test_collection_buffer_and_update_make_every_tensor_on_the_runs_device(alg):
    run = build_run(small(alg))
    actor = AgentActor(run.learner.policy, run.learner.inputs)
    play = lambda obs, s, t: actor(obs, 0.5, run.generator)  # noqa: E731
    run.buffer.insert(collect_episodes(run.env, play))
    run.learner.update(run.buffer.sample(4, run.generator), run.generator)  # the optimisers' own state, first
    with torch.device("meta"):
        actor.reset(run.env.num_envs)
        run.buffer.insert(collect_episodes(run.env, play))
        losses = run.learner.update(run.buffer.sample(4, run.generator), run.generator)
    assert all(torch.isfinite(torch.tensor(v)) for v in losses.values())


@pytest.mark.parametrize("actions", ["discrete", "continuous"])
def test_the_on_policy_learner_samples_and_updates_on_the_runs_device(actions):
    env_args = {"n_agents": 2, "actions": actions, "episode_limit": 20}
    config = resolve_train_config(
        {"env": "multi_cartpole", "env_args": env_args, "alg": "locppo", "num_envs": 4}
    )
    run = build_run(config)
    actor = training_actor(run)
    play = lambda obs, s, t: actor(obs, 0.0, run.generator)  # noqa: E731 - a generator: it samples
    run.learner.update(collect_episodes(run.env, play), run.generator)  # the optimisers' own state, first
    with torch.device("meta"):
        actor.reset(run.env.num_envs)
        losses = run.learner.update(collect_episodes(run.env, play), run.generator)
    assert all(torch.isfinite(torch.tensor(v)) for v in losses.values())


def test_a_run_and_its_evaluation_name_their_device(tmp_path):
    from locfacmac.evaluation import evaluate

    config = small("locfacmac", device="cpu")
    assert config.device == "cpu" and config.to_dict()["device"] == "cpu"
    train(config, tmp_path, show_progress=False)
    with torch.device("meta"):
        found = evaluate(tmp_path / "final.pt", episodes=4, seed=1, device="cpu")
    assert found.episodes == 4


@pytest.mark.parametrize("mode", ["batched", "rollout"])
def test_discovery_makes_every_tensor_on_its_device(mode):
    settings = {"env": "hallway", "env_args": SMALL, "mode": mode, "device": "cpu"}
    settings.update({"rollout_states": 8, "rollout_horizon": 4} if mode == "rollout" else {"steps": 300})
    config = discover_config(settings)
    with torch.device("meta"):
        found = discover(config, show_progress=False)
    assert found.xi.shape == (5, 5)


def test_a_device_torch_cannot_use_is_refused_by_name():
    from groundwork.errors import InvalidInput

    with pytest.raises(InvalidInput, match="device must be cpu, cuda or cuda:N, got 'tpu'"):
        small("qmix", device="tpu")
    if not torch.cuda.is_available():
        with pytest.raises(InvalidInput, match="torch sees no GPU here"):
            small("qmix", device="cuda")
