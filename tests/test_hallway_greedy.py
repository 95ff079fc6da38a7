"""The hallway's greedy diagnosis (benchmarks/hallway_greedy.py) on a checkpoint it can read."""

import pytest
import torch

from benchmarks import hallway_greedy
from locfacmac.train_config import resolve_train_config
from locfacmac.training import train

TINY = {"groups": [[0, 1], [2, 3]], "chain_length": 2, "episode_limit": 12}


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    out = tmp_path_factory.mktemp("hallway")
    config = resolve_train_config(
        {"env": "hallway", "env_args": TINY, "steps": 300, "num_envs": 4, "batch_size": 4, "test_episodes": 4}
    )
    train(config, out, show_progress=False)
    return out / "final.pt"


def test_a_held_pair_of_greedy_groups_is_counted_as_stuck(checkpoint, monkeypatch):
    # an actor that always walks: every start with both groups level holds them back for good
    act = hallway_greedy.AgentActor.__call__

    def walk(self, obs, epsilon=0.0, generator=None):
        act(self, obs, epsilon, generator)  # the net still runs, for the logit margins
        return torch.ones(obs.shape[:2], dtype=torch.long)

    monkeypatch.setattr(hallway_greedy.AgentActor, "__call__", walk)
    row = hallway_greedy.play(hallway_greedy.load_policy(checkpoint), 64, 0, 0.0, stuck=5)
    # chain 2: a group arrives whole on step 0 (both start at 1) or on step 1 (both at 2)
    assert row["failed"] + row["scored"] + row["unfinished"] == pytest.approx(2.0)
    assert row["stuck"] == row["same_step"] > 0
    assert row["held_steps"] >= 2 * 5 * row["stuck"]


def test_the_table_has_a_greedy_and_an_exploring_row_per_checkpoint(checkpoint, capsys):
    assert hallway_greedy.main([str(checkpoint), "--episodes", "8"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 4 and "| greedy |" in lines[2] and "| epsilon 0.05 |" in lines[3]


def test_a_checkpoint_of_another_env_is_refused_in_one_line(tmp_path, capsys):
    config = resolve_train_config({"env": "multi_cartpole", "steps": 100, "num_envs": 2, "test_episodes": 2})
    train(config, tmp_path, show_progress=False)
    assert hallway_greedy.main([str(tmp_path / "final.pt")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"hallway_greedy: {tmp_path / 'final.pt'} was trained on 'multi_cartpole', not the hallway"
