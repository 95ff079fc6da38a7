"""Discovery by counterfactual rollouts (``--mode rollout``): the graphs it recovers, its
exact zeros, its determinism and its estimator on a hand-made case."""

import json

import numpy as np
import pytest
import torch

from depgraph.discover_config import discover_config
from depgraph.discovery import discover
from depgraph.rollouts import influence_of, rollout_steps
from locfacmac.envs import make_env
from studies.cli import main


def test_bcn_regions_are_recovered_exactly_and_non_neighbours_get_exactly_zero(tmp_path, capsys):
    main(["discover", "--env", "bcn", "--mode", "rollout", "--quiet", "--out", str(tmp_path)])
    summary = json.loads((tmp_path / "discovery.json").read_text())
    truth = make_env("bcn").true_graph()
    assert summary["edges"] == sorted([sorted(e) for e in truth.edges()])
    assert summary["recovery"]["roc_auc"] == 1.0 and summary["settings"]["mode"] == "rollout"
    xi = np.load(tmp_path / "xi.npy")
    apart = [(i, j) for i in range(9) for j in range(9) if i != j and not truth.has_edge(i, j)]
    assert all(xi[i, j] == 0.0 for i, j in apart), "under uniform play a robot out of reach moves nothing"
    assert all(xi[i, j] > 0 for i, j in truth.edges()) and all(xi[j, i] > 0 for i, j in truth.edges())
    assert "f1 1.00" in capsys.readouterr().out


def test_four_carts_give_the_line_and_the_budget_is_what_was_stepped():
    config = discover_config({"env": "multi_cartpole", "env_args": {"n_agents": 4}, "mode": "rollout"})
    assert config.rollout_horizon == 10  # multi_cartpole's default: 20 steps reach carts two apart too
    found = discover(config, show_progress=False)
    edges = {(i, j) for i in range(4) for j in range(4) if found.xi[i, j] > 0}
    assert edges == {(0, 1), (1, 0), (1, 2), (2, 1), (2, 3), (3, 2)}, found.xi
    # multi_cartpole has 2 actions: 256 states x 4 agents x 4 worlds x (2 values of a_j and the
    # repeated one, for the noise floor) x 10 steps at most
    assert 0 < found.env_steps <= rollout_steps(4, 2, 256, 2, 10) == 122_880


def test_the_same_seed_gives_the_same_xi_and_another_seed_another():
    def xi(seed):
        config = discover_config(
            {
                "env": "hallway",
                "env_args": {"groups": [[0, 1], [2, 3]], "chain_length": 2},
                "mode": "rollout",
                "rollout_states": 64,
                "seed": seed,
            }
        )
        return discover(config, show_progress=False).raw

    first = xi(0)
    assert np.array_equal(first, xi(0))
    assert not np.array_equal(first, xi(1))
    assert first[0, 1] > 0 and first[2, 3] > 0


def test_the_influence_is_the_largest_spread_over_a_j_at_any_first_action_of_i():
    # one state, 2 actions, 2 repeats: 4 worlds; agent 0's return is 1 only when a_0 = 1 and a_j = 1
    first = torch.tensor([[[0, 0], [1, 0], [0, 1], [1, 1]]])  # [S=1, W=4, N=2]
    a_j = torch.tensor([0.0, 1.0])
    returns = torch.zeros(1, 4, 2, 2)  # [S, W, a_j, N]
    returns[0, :, :, 0] = first[0, :, 0, None].float() * a_j  # depends on a_0 and a_j
    returns[0, :, :, 1] = 3.0  # agent 1: the same whatever a_j
    spread = influence_of(first, returns, A=2, repeats=2)
    assert spread.tolist() == [[0.25, 0.0]]  # Var of (0, 1) at a_0 = 1; nothing for agent 1


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        *(
            (["--set", f"{key}=0"], f"discover: {key} must be a positive integer, got 0")
            for key in ("rollout_states", "rollout_repeats", "rollout_horizon")
        ),
        (["--steps", "1000"], "--steps and --num-envs do not apply to --mode rollout"),
        (["--num-envs", "4"], "--steps and --num-envs do not apply to --mode rollout"),
    ],
)
def test_bad_rollout_settings_fail_before_any_work(tmp_path, capsys, extra, message):
    with pytest.raises(SystemExit) as exit_:
        main(["discover", "--env", "bcn", "--mode", "rollout", *extra, "--out", str(tmp_path / "d")])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and message in err
    assert len(err.splitlines()) == 1 and not (tmp_path / "d").exists()


def test_discovery_json_is_strict_json_when_a_recovery_score_is_undefined(tmp_path):
    import json

    from studies.cli import main

    args = ["--env-arg", "groups=[[0],[1],[2]]", "--env-arg", "chain_length=2"]  # no edges: AUC undefined
    main(
        [
            "discover",
            "--env",
            "hallway",
            *args,
            "--mode",
            "rollout",
            "--set",
            "rollout_states=8",
            "--quiet",
            "--out",
            str(tmp_path),
        ]
    )

    def refuse(token):
        raise AssertionError(f"{token} is not JSON")

    summary = json.loads((tmp_path / "discovery.json").read_text(), parse_constant=refuse)
    assert summary["recovery"]["roc_auc"] is None
