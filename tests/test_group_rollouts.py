"""Rollout discovery on large teams: random groups of agents moved at once, every pair read
from the same copies, and a binomial test that stays exact however many agents reach i."""

import json

import numpy as np
import pytest
import torch

import locfacmac.envs.bcn as bcn
from depgraph.discover_config import discover_config
from depgraph.discovery import discover
from depgraph.group_rollouts import MAX_SHARE, GroupSums, evidence_of, group_share, group_steps
from locfacmac.envs import make_env
from studies.cli import main


def edges_of(found):
    keep = found.evidence.significant()
    return {(min(i, j), max(i, j)) for i, j in zip(*np.nonzero(keep))}


def true_edges(env, **args):
    graph = make_env(env, num_envs=1, **args).true_graph()
    return {(min(a, b), max(a, b)) for a, b in graph.edges()}


def test_rollout_mode_moves_groups_above_twelve_agents_and_the_critics_screen_keeps_one_at_a_time():
    def design(**given):
        return discover_config({"env": "multi_cartpole", **given}).rollout_design

    assert design(env_args={"n_agents": 12}, mode="rollout") == "one"
    assert design(env_args={"n_agents": 13}, mode="rollout") == "group"
    assert design(env_args={"n_agents": 48}) == "one"  # the critic modes' screen
    assert design(env_args={"n_agents": 48}, mode="rollout", rollout_design="one") == "one"
    assert design(env_args={"n_agents": 6}, mode="rollout", rollout_design="group") == "group"
    assert group_share(100, 10.0) == pytest.approx(0.1) and group_share(16, 10.0) == MAX_SHARE


def test_bcn_four_by_four_is_recovered_exactly_at_the_defaults_in_the_budget_it_states():
    args = {"rows": 4, "cols": 4}
    found = discover(
        discover_config({"env": "bcn", "env_args": args, "mode": "rollout"}), show_progress=False
    )
    assert edges_of(found) == true_edges("bcn", **args)
    assert found.env_steps == group_steps(2048, 4, 8, 20)
    # the neighbours' influence stands above every other pair's
    truth = np.zeros((16, 16), dtype=bool)
    for i, j in true_edges("bcn", **args):
        truth[i, j] = truth[j, i] = True
    assert found.raw[truth].min() > 0 and found.raw[truth].mean() > 5 * found.raw[~truth].mean()


def test_sixteen_carts_without_springs_give_no_edge_and_the_one_line_says_so(tmp_path, capsys):
    out = tmp_path / "d"
    main(
        [
            "discover",
            "--env",
            "multi_cartpole",
            "--mode",
            "rollout",
            "--env-arg",
            "n_agents=16",
            "--env-arg",
            "spring_k=0",
            "--set",
            "group_states=512",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    summary = json.loads((out / "discovery.json").read_text())
    assert summary["edges"] == [] and summary["settings"]["rollout_design"] == "group"
    assert "no dependency cleared" in capsys.readouterr().out


def test_the_same_seed_gives_the_same_xi_and_another_seed_another():
    def run(seed):
        config = discover_config(
            {
                "env": "multi_cartpole",
                "env_args": {"n_agents": 16},
                "mode": "rollout",
                "group_states": 64,
                "seed": seed,
            }
        )
        return discover(config, show_progress=False).raw

    assert np.array_equal(run(3), run(3)) and not np.array_equal(run(3), run(4))


def test_continuous_bcn_moves_its_groups_by_fresh_draws_and_finds_the_grid():
    args = {"rows": 4, "cols": 4, "actions": "continuous"}
    found = discover(
        discover_config({"env": "bcn", "env_args": args, "mode": "rollout"}), show_progress=False
    )
    truth = true_edges("bcn", **args)
    kept = edges_of(found)
    # a velocity command moves a robot less than a push does: 39 of 42 at the defaults, 42 at
    # twice the states
    assert len(kept & truth) >= 0.9 * len(truth) and not kept - truth


def test_the_test_stays_exact_where_other_agents_move_i_in_most_copies():
    # agent 0's return moves whenever agent 1 or agent 2 is moved; agent 3 reaches no one
    generator = torch.Generator().manual_seed(0)
    M, K, N, q = 4000, 8, 4, 0.3
    member = torch.rand(M, K, N, generator=generator) < q
    base = torch.zeros(M, N, dtype=torch.float64)
    changed = torch.zeros(M, K, N, dtype=torch.float64)
    changed[..., 0] = member[..., 1].double() * 1.0 + member[..., 2].double() * 0.5
    sums = GroupSums(N)
    sums.add(base, changed, base.clone(), member)
    env = make_env("multi_cartpole", num_envs=1, n_agents=N)
    xi, evidence = evidence_of(sums, env, q, "a test")
    assert evidence.p[0, 1] < 1e-12 and evidence.p[0, 2] < 1e-12
    assert evidence.p[0, 3] > 0.01  # moved at the chance rate q among the copies that moved 0
    assert evidence.significant().tolist() == [
        [False, True, True, False],
        [False, False, False, False],
        [False, False, False, False],
        [False, False, False, False],
    ]
    assert xi[0, 1] > xi[0, 2] > 10 * xi[0, 3]  # 3: only chance overlaps with the moves of 1 and 2


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (
            ["--set", "rollout_design=each"],
            "discover: rollout_design must be one of auto, one, group, got 'each'",
        ),
        (["--set", "group_size=0"], "discover: group_size must be a positive number, got 0"),
        (["--set", "group_copies=0"], "discover: group_copies must be a positive integer, got 0"),
    ],
)
def test_bad_group_settings_are_one_line_and_leave_nothing(tmp_path, capsys, extra, message):
    with pytest.raises(SystemExit) as exit_:
        main(
            ["discover", "--env", "multi_cartpole", "--mode", "rollout", "--out", str(tmp_path / "d"), *extra]
        )
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "d").exists()


@pytest.mark.parametrize("penalty", [0.0, 0.5])
def test_large_bcn_grids_gather_the_same_rewards_the_dense_maps_give(monkeypatch, penalty):
    args = {"rows": 5, "cols": 5, "collision_penalty": penalty, "robot_radius": 0.2}
    gathered = make_env("bcn", num_envs=256, seed=1, **args)
    monkeypatch.setattr(bcn, "GATHER_ABOVE", 10**6)
    dense = make_env("bcn", num_envs=256, seed=1, **args)
    assert gathered.gathered and not dense.gathered
    generator = torch.Generator().manual_seed(0)
    gathered.reset()
    dense.reset()
    for _ in range(60):
        actions = gathered.random_actions(generator)
        got, expected = gathered.step_rewards(actions)[0], dense.step(actions)[2]
        assert torch.allclose(got, expected, atol=1e-6)
    assert expected.abs().sum() > 0  # robots covered landmarks (and, with the penalty, collided)


def test_step_rewards_gives_steps_rewards_and_ends_without_observing(monkeypatch):
    one, other = (make_env("multi_cartpole", num_envs=8, seed=2, n_agents=6) for _ in range(2))
    one.reset()
    other.reset()
    monkeypatch.setattr(other, "observe", lambda: pytest.fail("observed"))
    generator = torch.Generator().manual_seed(0)
    for _ in range(40):
        actions = one.random_actions(generator)
        _, _, rewards, terminated, truncated, _ = one.step(actions)
        got = other.step_rewards(actions)
        assert (
            torch.equal(got[0], rewards)
            and torch.equal(got[1], terminated)
            and torch.equal(got[2], truncated)
        )
