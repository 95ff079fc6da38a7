"""Dependency discovery end to end on a small hallway and on four coupled cart-poles, and its
command line's bad input."""

import json

import numpy as np
import pytest

from depgraph.exports import load_graph
from studies.cli import main

HALLWAY = [
    "--env",
    "hallway",
    "--env-arg",
    "groups=[[0,1],[2,3]]",
    "--env-arg",
    "chain_length=2",
    "--env-arg",
    "episode_limit=30",
]


def test_small_hallway_xi_is_larger_within_groups_and_the_default_threshold_finds_them(tmp_path, capsys):
    main(["discover", *HALLWAY, "--steps", "8000", "--num-envs", "4", "--quiet", "--out", str(tmp_path)])
    xi = np.load(tmp_path / "xi.npy")
    within = [xi[0, 1], xi[1, 0], xi[2, 3], xi[3, 2]]
    across = [xi[i, j] for i in (0, 1) for j in (2, 3)] + [xi[j, i] for i in (0, 1) for j in (2, 3)]
    assert min(within) > max(across), xi
    summary = json.loads((tmp_path / "discovery.json").read_text())
    assert summary["edges"] == [[0, 1], [2, 3]] and summary["recovery"]["f1"] == 1.0
    assert summary["recovery"]["roc_auc"] == 1.0 and summary["threshold"]["rule"] == "otsu"
    for name in (
        "xi.csv",
        "graph.graphml",
        "graph.json",
        "edges.csv",
        "adjacency.csv",
        "edge_index.pt",
        "xi_heatmap.png",
        "graph.png",
    ):
        assert (tmp_path / name).stat().st_size > 0, name
    assert sorted(load_graph(tmp_path / "graph.graphml", 4).edges) == [(0, 1), (2, 3)]
    assert "f1 1.00" in capsys.readouterr().out
    # the hallway's discovery defaults: uniform play, a reward reserve, rows scaled to one another
    settings = summary["settings"]
    assert (settings["pair_policy"], settings["reward_reserve"], settings["normalise"]) == (
        "uniform",
        0.5,
        "row",
    )
    assert (settings["steps"], settings["num_envs"]) == (8000, 4)  # given on the command line, so kept
    raw = np.load(tmp_path / "xi_raw.npy")
    assert np.allclose(xi, raw / raw.max(1, keepdims=True))


def test_discovery_defaults_come_from_the_env_beneath_what_the_caller_gives():
    from depgraph.discover_config import discover_config

    hallway = discover_config({"env": "hallway"})
    assert (hallway.steps, hallway.num_envs, hallway.normalise, hallway.reward_reserve) == (
        400_000,
        64,
        "row",
        0.5,
    )
    bcn = discover_config({"env": "bcn", "steps": 1000})
    assert (bcn.steps, bcn.num_envs, bcn.normalise, bcn.reward_reserve, bcn.pair_policy) == (
        1000,
        8,
        "none",
        0.0,
        "greedy",
    )


def test_four_carts_on_springs_give_exactly_the_line_at_the_default_threshold(tmp_path):
    # multi_cartpole's discovery defaults (DISCOVER_DEFAULTS), whole: 160k steps of fresh play
    # at 1 update per batch.  At 60k steps (a quarter of the updates) only one neighbour pair
    # cleared its placebos' floor.
    main(
        [
            "discover",
            "--env",
            "multi_cartpole",
            "--env-arg",
            "n_agents=4",
            "--quiet",
            "--out",
            str(tmp_path),
        ]
    )
    summary = json.loads((tmp_path / "discovery.json").read_text())
    assert summary["edges"] == [[0, 1], [1, 2], [2, 3]], np.load(tmp_path / "xi.npy")
    assert summary["recovery"]["f1"] == 1.0 and summary["threshold"]["rule"] == "otsu"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--threshold", "quantile:2"], "threshold 'quantile:2': expected a number, quantile:Q"),
        (["--symmetrise", "sum"], "--symmetrise must be one of max, mean, min, got 'sum'"),
        (["--steps", "0"], "discover: steps must be a positive integer, got 0"),
        (["--set", "lr=-1"], "discover: lr must be a positive number, got -1"),
        (["--set", "normalise=column"], "discover: normalise must be one of none, row, got 'column'"),
        (["--set", "reward_reserve=1"], "discover: reward_reserve must be a share in [0, 1), got 1"),
        (["--set", "critic_floor=2"], "discover: critic_floor must be true or false, got 2"),
        (["--set", "ghosts=random"], "discover: ghosts must be one of batch, fixed, got 'random'"),
        (["--set", "batch_size=1"], "discover: critic_floor needs batch_size of at least 2"),
    ],
)
def test_bad_discovery_settings_fail_before_any_work(tmp_path, capsys, extra, message):
    with pytest.raises(SystemExit) as exit_:
        main(["discover", *HALLWAY, "--out", str(tmp_path / "d"), *extra])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "d").exists()


def test_sequential_mode_trains_one_critic_per_pair_and_fills_xi():
    from depgraph.discover_config import discover_config
    from depgraph.discovery import discover

    config = discover_config(
        {
            "env": "hallway",
            "env_args": {"groups": [[0, 1], [2]], "chain_length": 2, "episode_limit": 10},
            "steps": 300,
            "num_envs": 4,
            "mode": "sequential",
        }
    )
    found = discover(config, show_progress=False)
    # one run per ordered pair, each collecting 4 episodes of at most 10 steps at a time until 300
    assert 6 * 300 <= found.env_steps < 6 * (300 + 4 * 10)
    assert found.xi.shape == (3, 3) and np.all(np.diag(found.xi) == 0)
    off = found.xi[~np.eye(3, dtype=bool)]
    assert np.isfinite(off).all() and (off > 0).all()
