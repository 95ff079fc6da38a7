"""The scripted reference policies reach what they promise, and learning results are read
as a share of them (metrics.csv, evaluate, the CLI)."""

import csv

import pytest

from locfacmac.envs import make_env
from locfacmac.envs.reference import random_return, reference_return
from locfacmac.evaluation import evaluate
from locfacmac.train_config import resolve_train_config
from locfacmac.training import train
from studies.cli import main


@pytest.mark.parametrize(
    "args",
    [
        {},
        {"groups": [[0, 1], [2, 3]], "chain_length": 2, "episode_limit": 30},
        {"groups": [[0], [1, 2, 3], [4, 5]], "chain_length": [3, 1, 2, 3, 1, 2]},
    ],
)
def test_the_hallway_reference_is_the_maximum_every_group_scores(args):
    groups = make_env("hallway", **args).reward_groups
    found = reference_return("hallway", args, episodes=128, seed=5)
    assert (found.mean, found.low, found.high) == (len(groups),) * 3


def test_a_hallway_too_short_for_every_group_scores_the_groups_that_fit():
    args = {"groups": [[0, 1], [2, 3], [4, 5]], "chain_length": 2, "episode_limit": 3}
    assert reference_return("hallway", args, episodes=64).mean == 2  # steps 2 and 3; the third needs 4


@pytest.mark.parametrize("n", [2, 6])
def test_the_cartpole_reference_balances_every_pole_for_the_whole_episode(n):
    assert reference_return("multi_cartpole", {"n_agents": n}, episodes=64).mean == 300 * n


def test_the_bcn_reference_covers_most_landmarks_most_of_the_time():
    found = reference_return("bcn", {}, episodes=128)
    assert 0.85 * 9 * 50 <= found.mean <= 9 * 50
    assert found.mean > 7 * random_return("bcn", {}, episodes=128).mean


# the scale issue's large tasks: 48 agents of the hallway in 20 groups, 100 carts, bcn 10 x 10
HALLWAY_48 = [[3 * g, 3 * g + 1, 3 * g + 2] for g in range(8)] + [[24 + 2 * g, 25 + 2 * g] for g in range(12)]


@pytest.mark.parametrize(
    ("name", "args", "reference", "edges"),
    [
        ("hallway", {"groups": HALLWAY_48}, 20, 8 * 3 + 12 * 1),  # every pair inside a group
        ("multi_cartpole", {"n_agents": 100}, 100 * 300, 99),  # the line
        ("bcn", {"rows": 10, "cols": 10}, None, 2 * 10 * 9 + 2 * 9 * 9),  # rows, columns, diagonals
    ],
)
def test_the_large_tasks_bring_their_reference_and_true_graph(name, args, reference, edges):
    env = make_env(name, num_envs=2, **args)
    assert env.n_agents in (48, 100) and env.true_graph().number_of_edges() == edges
    found = reference_return(name, args, episodes=32)
    if reference is not None:
        assert found.mean == reference
    else:  # each robot covers its landmark most of the time, far above random play
        assert 0.8 * 100 * 50 <= found.mean <= 100 * 50
        assert found.mean > 5 * random_return(name, args, episodes=32).mean


def test_envs_reference_prints_the_mean_first_then_its_interval(capsys):
    main(["envs", "reference", "--env", "multi_cartpole", "--env-arg", "n_agents=3", "--episodes", "16"])
    first = capsys.readouterr().out.splitlines()[0]
    assert first.split()[0] == "900" and first.startswith("900 (95% CI 900 to 900) over 16 episodes")
    assert "the random policy scores" in first


def test_training_and_evaluation_report_the_share_of_the_reference(tmp_path):
    args = {"groups": [[0, 1], [2, 3]], "chain_length": 2, "episode_limit": 12}
    config = resolve_train_config(
        dict(
            env="hallway",
            env_args=args,
            steps=300,
            num_envs=4,
            batch_size=4,
            log_interval=100,
            test_episodes=8,
            buffer_episodes=16,
        )
    )
    train(config, tmp_path, show_progress=False)
    rows = list(csv.DictReader((tmp_path / "metrics.csv").open()))
    for row in rows:
        assert float(row["test_fraction_of_reference"]) == pytest.approx(float(row["test_return_mean"]) / 2)
    found = evaluate(tmp_path / "final.pt", episodes=16, seed=1)
    assert found.reference == 2 and found.fraction_of_reference == pytest.approx(found.mean / 2)
    assert "% of the reference policy's 2" in found.describe()
