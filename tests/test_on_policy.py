"""The on-policy learner (ippo, mappo, locppo): PPO over the blocks of a partition.

Learning tests run the recipe on tiny tasks, each well under a minute; the equality tests
show locppo reducing to ippo (singletons, kappa 0) and to mappo (one block whose
neighbourhood's observations are the state), as ``algorithms.py`` has locfacmac reduce
to facmac."""

import csv
import re

import pytest
import torch

from locfacmac.envs import make_env
from locfacmac.envs.rollout import run_policy
from locfacmac.evaluation import evaluate
from locfacmac.learners.on_policy import BlockValues, ReturnScale
from locfacmac.metrics_log import TIMING_COLUMNS
from locfacmac.train_config import resolve_train_config
from locfacmac.training import build_run, train

HALLWAY = {"groups": [[0, 1], [2, 3]], "chain_length": 2, "episode_limit": 30}


def random_return(name, **env_args):
    return run_policy(make_env(name, num_envs=256, seed=7, **env_args), 400).mean_return


@pytest.mark.parametrize(("alg", "actions"), [("ippo", "discrete"), ("mappo", "continuous")])
def test_ppo_on_two_cart_poles_at_the_recipe_doubles_the_random_return(tmp_path, alg, actions):
    env_args = {"n_agents": 2, "actions": actions}
    config = resolve_train_config(
        dict(env="multi_cartpole", env_args=env_args, alg=alg, steps=30_000, log_interval=10_000)
    )
    train(config, tmp_path, show_progress=False)
    reached = evaluate(tmp_path / "best.pt", episodes=64, seed=3).mean
    baseline = random_return("multi_cartpole", **env_args)
    # seeds 0-2 reached 5.2-9.7x (ippo, discrete) and 2.7-3.3x (mappo, continuous) random play
    assert reached >= 2 * baseline, f"{alg} reached a greedy return of {reached:.1f}, random {baseline:.1f}"


def test_locppo_learns_the_small_hallway_well_beyond_random(tmp_path):
    config = resolve_train_config(
        dict(env="hallway", env_args=HALLWAY, alg="locppo", steps=15_000, log_interval=5_000)
    )
    train(config, tmp_path, show_progress=False)
    reached = evaluate(tmp_path / "best.pt", episodes=200, seed=3).mean
    baseline = random_return("hallway", **HALLWAY)
    assert baseline < 0.3  # seeds 1 and 2 reached 0.81 ("everyone walks")
    assert reached >= 0.6, f"locppo reached a greedy return of {reached:.3f} (random {baseline:.3f})"


def metrics(path):
    rows = list(csv.DictReader(open(path / "metrics.csv")))
    return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in rows]


def short_run(tmp_path, name, **settings):
    config = resolve_train_config(
        dict(env="hallway", env_args=HALLWAY, steps=1_500, log_interval=500, test_episodes=8, **settings)
    )
    train(config, tmp_path / name, show_progress=False)
    return metrics(tmp_path / name)


def test_locppo_over_singletons_at_kappa_0_is_ippo(tmp_path):
    ippo = short_run(tmp_path, "ippo", alg="ippo")
    assert ippo and all(row["epsilon"] == "" for row in ippo)  # it samples its policy: no epsilon
    assert ippo == short_run(tmp_path, "locppo", alg="locppo", partition="singletons", kappa=0)
    assert ippo != short_run(tmp_path, "kappa1", alg="locppo", partition="singletons", kappa=1)


def test_locppo_over_one_block_is_mappo_where_the_state_is_the_observations(tmp_path):
    # the hallway's state is its observations side by side; the time input would be read
    # once in the state and once per agent in the observations, so it is left out here
    mappo = short_run(tmp_path, "mappo", alg="mappo", time_input="none")
    assert mappo == short_run(tmp_path, "locppo", alg="locppo", partition="single", time_input="none")


def test_a_blocks_value_reads_only_its_neighbourhood():
    values = BlockValues(((0, 1), (2,)), n_agents=3, obs_dim=3, state_dim=9, reads="neighbourhood", hidden=8)
    obs = torch.randn(5, 3, 3)
    moved = obs.clone()
    moved[:, 2] += 1.0  # agent 2 is in block 1's neighbourhood only
    before, after = values(obs, torch.zeros(5, 9)), values(moved, torch.zeros(5, 9))
    assert torch.equal(before[:, 0], after[:, 0]) and not torch.equal(before[:, 1], after[:, 1])


def test_the_return_scale_is_the_running_mean_and_spread_of_every_rollout():
    scale, generator = ReturnScale(2), torch.Generator().manual_seed(0)
    parts = [torch.randn(n, 2, generator=generator) * 5 + 3 for n in (7, 20, 1)]
    for part in parts:
        scale.add(part)
    every = torch.cat(parts).double()
    assert torch.allclose(scale.mean, every.mean(0)) and torch.allclose(
        scale.std(), every.std(0, correction=0)
    )
    returns = torch.randn(4, 2)
    assert torch.allclose(scale.returns(scale.normalised(returns)), returns, atol=1e-6)


def test_training_samples_the_policy_and_greedy_tests_take_its_mode():
    config = resolve_train_config(dict(env="hallway", env_args=HALLWAY, alg="mappo"))
    run = build_run(config)
    out = torch.tensor([[[4.0, 0.0, -4.0]] * 4] * 2000)  # [B, N, A]: action 0 has p = 0.98
    drawn = run.learner.sample(out, torch.Generator().manual_seed(0))
    share = (drawn == 0).double().mean().item()
    assert 0.97 < share < 0.99 and set(drawn.unique().tolist()) <= {0, 1, 2}


def test_ppo_settings_out_of_range_are_one_clear_error():
    from groundwork.errors import InvalidInput

    for key, value, message in [
        ("ppo_epochs", 0, "ppo_epochs must be a positive integer"),
        ("gae_lambda", 1.5, "gae_lambda must be a number in [0, 1]"),
        ("ppo_clip", 0, "ppo_clip must be a positive number"),
        ("exploration", "block", "explores by sampling its policy"),
    ]:
        with pytest.raises(InvalidInput, match=re.escape(message)):
            resolve_train_config({"env": "hallway", "alg": "locppo", key: value})
