"""Learning: short runs on small tasks must reach a return, not just run.  Each test
trains for well under 2 minutes on 2 cores.

Loc-FACMAC on the 2 x 2 hallway runs the hallway's tuned profile (``profile=tuned``): the default recipe
does not learn it yet (0.82 of 2, "everyone walks", on 5 of 5 seeds within 50k steps;
BENCHMARKS.md, "Learning out of the box").  There the learning issue's goal was 95% of
the maximum return of 2 within 50k steps, and this test asserts 90% (BENCHMARKS.md,
"Learning"): Loc-FACMAC at the tuned profile reached 2.0 on 4 of 5 seeds, first at
15-30k steps (seed 1, the one tested here, at 17.5k); seed 3 stayed at 1.5.  QMIX is
held to what it reaches reliably at the recipe, well above the random policy's return.
The carts run the recipe, with no setting of their own.
"""

import pytest

from locfacmac.envs import make_env
from locfacmac.envs.rollout import run_policy
from locfacmac.evaluation import evaluate
from locfacmac.train_config import resolve_train_config
from locfacmac.training import train

HALLWAY = {"groups": [[0, 1], [2, 3]], "chain_length": 2, "episode_limit": 30}


def random_return(name, **env_args):
    return run_policy(make_env(name, num_envs=256, seed=7, **env_args), 400).mean_return


def test_locfacmac_reaches_90_percent_of_the_small_hallways_maximum(tmp_path):
    config = resolve_train_config(
        dict(
            env="hallway",
            env_args=HALLWAY,
            alg="locfacmac",
            profile="tuned",
            steps=20_000,
            seed=1,
            log_interval=2_500,
        )
    )
    train(config, tmp_path, show_progress=False)
    reached = evaluate(tmp_path / "best.pt", episodes=200, seed=3).mean
    assert reached >= 0.9 * 2, f"greedy return {reached:.3f} of a maximum of 2"


def test_qmix_learns_the_small_hallway_well_beyond_random(tmp_path):
    config = resolve_train_config(
        dict(
            env="hallway",
            env_args=HALLWAY,
            alg="qmix",
            steps=12_000,
            num_envs=4,
            batch_size=32,
            epsilon_anneal_steps=5_000,
            log_interval=4_000,
            checkpoint_interval=12_000,
        )
    )
    train(config, tmp_path, show_progress=False)
    reached = evaluate(tmp_path / "final.pt", episodes=200, seed=3).mean
    baseline = random_return("hallway", **HALLWAY)
    assert baseline < 0.3
    assert reached >= 0.6, f"qmix reached a greedy return of {reached:.3f} (random {baseline:.3f})"


@pytest.mark.parametrize("reads", ["state", "neighbourhood"])
def test_two_cart_poles_at_the_recipe_triple_the_random_return(tmp_path, reads):
    config = resolve_train_config(
        dict(
            env="multi_cartpole",
            env_args={"n_agents": 2},
            alg="locfacmac",
            mixer_reads=reads,
            steps=15_000,
            log_interval=5_000,
            checkpoint_interval=15_000,
        )
    )
    train(config, tmp_path, show_progress=False)
    reached = evaluate(tmp_path / "best.pt", episodes=64, seed=3).mean
    baseline = random_return("multi_cartpole", n_agents=2)
    assert reached >= 3 * baseline, f"greedy return {reached:.1f}, random {baseline:.1f}"
