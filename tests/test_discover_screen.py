"""Critic discovery on large teams: a rollout screen chooses the pairs that get a critic,
every pair left out is reported as not measured, and the critics' test corrects for the
pairs it made."""

import csv
import json

import numpy as np
import pytest
import torch

import depgraph.discovery as discovery
from depgraph.critic_mode import placebo_pairs, some_steps
from depgraph.discover_config import PAIR_LR_SCALE, PAIR_ROWS, discover_config
from depgraph.report import write_discovery
from depgraph.significance import holm
from locfacmac.envs import make_env
from locfacmac.learners.common import Steps
from studies.cli import main

TINY = "pettingzoo/tests.fixtures.tiny_parallel"


def test_teams_of_twelve_or_more_are_screened_by_rollouts_and_smaller_ones_keep_every_pair():
    def chosen(**given):
        config = discover_config({"env": "multi_cartpole", **given})
        return config.screen, config.pair_rows

    assert chosen(env_args={"n_agents": 6}) == ("none", 0)
    assert chosen(env_args={"n_agents": 11}) == ("none", 0)
    # from 12 the screen starts, and above 12 each update reads PAIR_ROWS drawn steps
    assert chosen(env_args={"n_agents": 12}) == ("rollout", 0)
    assert discover_config({"env": "hallway"}).screen == "rollout"  # the paper's 12 agents
    assert chosen(env_args={"n_agents": 13}) == ("rollout", PAIR_ROWS)
    assert chosen(env_args={"n_agents": 48}, screen="none") == ("none", PAIR_ROWS)
    assert chosen(env_args={"n_agents": 48}, pair_rows=0) == ("rollout", 0)
    assert chosen(env_args={"n_agents": 6}, screen="rollout") == ("rollout", 0)
    assert discover_config({"env": TINY}).screen == "none"  # no copies to restore
    # large teams' pair critics learn PAIR_LR_SCALE times faster than the env's own rate,
    # unless the user names one
    small = discover_config({"env": "multi_cartpole", "env_args": {"n_agents": 6}}).pair_lr
    large = discover_config({"env": "multi_cartpole", "env_args": {"n_agents": 48}}).pair_lr
    assert large == pytest.approx(PAIR_LR_SCALE * small) and small == 0.001
    assert (
        discover_config({"env": "multi_cartpole", "env_args": {"n_agents": 48}, "pair_lr": 0.002}).pair_lr
        == 0.002
    )
    assert discover_config({"env": "bcn", "env_args": {"rows": 4, "cols": 4}}).pair_lr == pytest.approx(
        0.0015
    )


@pytest.mark.parametrize(
    ("env", "extra", "message"),
    [
        (
            TINY,
            ["--set", "screen=rollout"],
            "discover: screen=rollout needs an env whose copies can be saved and restored, and "
            f"{TINY} declares no copy_state: set screen=none",
        ),
        (
            "multi_cartpole",
            ["--set", "screen=all"],
            "discover: screen must be one of auto, none, rollout, got 'all'",
        ),
        ("multi_cartpole", ["--set", "screen_p=0"], "discover: screen_p must be a number in (0, 1], got 0"),
        (
            "multi_cartpole",
            ["--set", "pair_rows=-1"],
            "discover: pair_rows must be a non-negative integer, got -1",
        ),
    ],
)
def test_bad_screen_settings_are_one_line_and_leave_nothing(tmp_path, capsys, env, extra, message):
    with pytest.raises(SystemExit) as exit_:
        main(["discover", "--env", env, "--out", str(tmp_path / "d"), *extra])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "d").exists()


def test_holm_over_a_family_counts_only_the_tests_made():
    p = np.array([[1.0, 0.01, 0.04], [0.03, 1.0, 0.5], [0.2, 0.011, 1.0]])
    within = np.array([[False, True, False], [True, False, False], [False, True, False]])
    adjusted = holm(p, within)
    # three tests: 0.01, 0.011, 0.03 -> x3, x2, x1, running max; the rest are not tested
    assert adjusted[0, 1] == pytest.approx(0.03) and adjusted[2, 1] == pytest.approx(0.03)
    assert adjusted[1, 0] == pytest.approx(0.03)
    assert adjusted[0, 2] == adjusted[1, 2] == adjusted[2, 0] == 1.0


def test_a_pair_critic_update_reads_the_drawn_steps_of_its_batch_and_keeps_their_rows_aligned():
    mask = torch.tensor([[1.0, 1.0, 1.0, 0.0], [1.0, 1.0, 1.0, 1.0]])
    steps = Steps.of(mask)
    assert some_steps(steps, 0, torch.Generator().manual_seed(0)) is steps
    assert some_steps(steps, 7, torch.Generator().manual_seed(0)) is steps  # not fewer than the 7 there are
    drawn = some_steps(steps, 4, torch.Generator().manual_seed(0))
    assert len(set(drawn.taken.tolist())) == 4 and set(drawn.taken.tolist()) <= set(steps.taken.tolist())
    # a step's row in the [B, T+1] layout and in the [B, T] layout name the same (episode, t)
    assert [(int(r) // 5, int(r) % 5) for r in drawn.taken] == [
        (int(r) // 4, int(r) % 4) for r in drawn.taken_flat
    ]


def test_every_agent_keeps_its_placebos_however_few_pairs_the_screen_left():
    one = torch.tensor([[0, 1]])
    assert placebo_pairs(one, 4, 2, one_pair=True).tolist() == [[0, 5]]
    assert placebo_pairs(one, 4, 2).tolist() == [
        [0, 5],
        [0, 6],
        [1, 6],
        [1, 7],
        [2, 7],
        [2, 4],
        [3, 4],
        [3, 5],
    ]


def test_the_screen_gives_critics_to_the_pairs_it_keeps_and_reports_the_rest_as_not_measured(
    tmp_path, monkeypatch
):
    trained = []
    train_pairs = discovery.train_pairs

    def recorded(config, pairs, *args):
        trained.append(pairs.tolist())
        return train_pairs(config, pairs, *args)

    monkeypatch.setattr(discovery, "train_pairs", recorded)
    config = discover_config(
        {
            "env": "multi_cartpole",
            "env_args": {"n_agents": 6},
            "screen": "rollout",
            "steps": 3000,
            "pair_rows": 128,
        }
    )
    found = discovery.discover(config, show_progress=False)
    screen = found.screen
    kept = screen.measured
    assert np.array_equal(kept, (screen.p <= config.screen_p) & ~np.eye(6, dtype=bool))
    assert all(kept[i, i + 1] and kept[i + 1, i] for i in range(5))  # the line's pairs all pass
    assert 10 <= kept.sum() < 30  # and most others do not
    assert trained == [sorted(map(list, np.argwhere(kept).tolist()))]
    assert (found.raw[~kept] == 0).all() and (found.raw[kept] > 0).all()
    evidence = found.evidence
    assert (evidence.p[~kept] == 1).all()
    assert np.allclose(evidence.p_adjusted, holm(evidence.p, kept))  # the family is the pairs tested
    assert screen.env_steps > 0 and found.env_steps >= screen.env_steps + config.steps  # both counted

    summary = write_discovery(tmp_path, config, found, make_env("multi_cartpole").true_graph())
    assert (
        summary["screen"]["measured_pairs"] == kept.sum()
        and summary["screen"]["not_measured"] == 30 - kept.sum()
    )
    assert "were not measured" in summary["screen"]["note"]
    assert np.array_equal(np.load(tmp_path / "measured.npy"), kept)
    rows = {(int(r["i"]), int(r["j"])): r for r in csv.DictReader(open(tmp_path / "pairs.csv"))}
    for (i, j), row in rows.items():
        assert row["measured"] == str(bool(kept[i, j]))
        assert (row["xi"] == "" and row["p_holm"] == "") == (not kept[i, j])
    listed = json.loads((tmp_path / "discovery.json").read_text())["significance"]["pairs"]
    assert all((p["xi"] is None) == (not kept[p["i"], p["j"]]) for p in listed)


def test_the_command_line_says_how_many_pairs_the_screen_left_out(tmp_path, capsys):
    args = "--env multi_cartpole --env-arg n_agents=4 --steps 600 --set screen=rollout --quiet"
    main(["discover", *args.split(), "--out", str(tmp_path)])
    kept = int(np.load(tmp_path / "measured.npy").sum())
    assert f"({kept} pairs measured, {12 - kept} left out by a rollout screen)" in capsys.readouterr().out


def test_a_null_team_above_twelve_is_screened_to_no_pair_and_no_critic_is_trained(tmp_path, capsys):
    args = "--env multi_cartpole --env-arg n_agents=16 --env-arg spring_k=0 --quiet"
    main(["discover", *args.split(), "--out", str(tmp_path)])
    summary = json.loads((tmp_path / "discovery.json").read_text())
    assert summary["edges"] == [] and summary["screen"]["measured_pairs"] == 0
    assert summary["env_steps"] == summary["screen"]["env_steps"]  # the critics never ran
    assert "a rollout screen of 240 ordered pairs, which left none for the pair critics" in summary["note"]
    assert "(0 pairs measured, 240 left out by a rollout screen)" in capsys.readouterr().out
    assert not np.load(tmp_path / "measured.npy").any()
