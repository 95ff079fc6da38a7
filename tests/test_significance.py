"""Discovery's noise floor: a repeated copy that measures the env's own noise, a sign test
of each pair against it with Holm's correction, and "no dependency found" as an answer on
tasks where nothing depends on anything."""

import csv
import json
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from depgraph.critic_mode import PairView, pair_targets
from depgraph.discover_config import discover_config
from depgraph.discovery import discover
from depgraph.graph import class_ratio, symmetrise
from depgraph.report import discovered_graph, one_class
from depgraph.significance import PairSums, evidence_from, holm, placebo_evidence
from locfacmac.buffer import EpisodeBatch, EpisodeBuffer
from locfacmac.learners.common import Steps
from studies.cli import main


def test_the_sign_test_holds_against_an_envs_own_noise_and_finds_a_true_effect():
    generator = torch.Generator().manual_seed(0)
    S, W, N = 200, 4, 3
    world = torch.randn(S, W, N, generator=generator)
    noise = lambda: 0.1 * torch.randn(S, W, N, generator=generator)  # noqa: E731 - the env's own, per copy
    base, changed, repeated = world + noise(), world + noise(), world + noise()
    changed[..., 1] += 0.3 * torch.randn(S, W, generator=generator)  # a_j moves agent 1, beyond the noise
    sums = PairSums(N)
    sums.add_tests(2, base, changed, repeated, A=2, repeats=2)  # j = 2
    evidence = evidence_from(sums, S)
    assert evidence.p[0, 2] > 0.01 and not evidence.significant()[0, 2]  # noise against noise
    assert evidence.significant()[1, 2] and evidence.details["moved"][1, 2] > 0.6
    assert evidence.floor[0, 2] == pytest.approx(0.5 * 0.01 / 2, rel=0.15)  # (A-1)/A x sigma^2 / repeats


def off_diagonal(matrix):
    """One placebo per pair: the agent of each and its xi."""
    rows, cols = np.nonzero(~np.eye(len(matrix), dtype=bool))
    return rows, matrix[rows, cols]


def test_the_placebo_test_finds_the_pair_far_above_its_rows_placebos_and_only_it():
    rng = np.random.default_rng(1)  # under this null the family-wise rate came out 0.05 over seeds 0-199
    N = 6
    scale = np.array([1.0, 10.0, 0.01, 1.0, 1.0, 100.0])[:, None]  # each agent's values on a scale of its own
    placebo = scale * np.exp(0.4 * rng.standard_normal((N, N)))
    xi = scale * np.exp(0.4 * rng.standard_normal((N, N)))  # drawn as the placebos are: no effect
    xi[2, 3] *= 30  # one real effect, on the quietest agent's row
    np.fill_diagonal(xi, 0)
    evidence = placebo_evidence(xi, *off_diagonal(placebo), np.ones(N), "a test")
    assert np.argwhere(evidence.significant()).tolist() == [[2, 3]]
    row = np.delete(placebo[2], 2)
    assert evidence.details["z"][2, 3] > 5 and evidence.floor[2, 3] == pytest.approx(
        np.exp(np.log(row).mean())
    )
    # a row's level is its own: the same 30x on the loudest row is found there too
    xi[5, 0] *= 30
    assert placebo_evidence(xi, *off_diagonal(placebo), np.ones(N), "a test").significant()[5, 0]
    # two placebos per agent, as batched discovery trains by default, still find both
    rows = np.repeat(np.arange(N), 2)
    two = placebo_evidence(xi, rows, placebo[rows, (rows + 1 + np.tile([0, 1], N)) % N], np.ones(N), "x")
    assert np.argwhere(two.significant()).tolist() == [[2, 3], [5, 0]]


def test_two_agents_pool_their_two_placebos_and_equal_placebos_leave_nothing_to_test():
    rows, placebo = np.array([0, 1]), np.array([1.0, 1.1])
    like = placebo_evidence(np.array([[0, 1.2], [1.0, 0]]), rows, placebo, np.ones(2), "x")
    assert np.isfinite(like.p).all() and not like.significant().any()
    far = placebo_evidence(np.array([[0, 1000.0], [1.0, 0]]), rows, placebo, np.ones(2), "x")
    assert far.significant().tolist() == [[False, True], [False, False]]  # one degree of freedom, still
    flat = placebo_evidence(np.full((3, 3), 2.0), *off_diagonal(np.full((3, 3), 1.0)), np.ones(3), "x")
    assert (flat.p == 1).all() and not flat.significant().any()


def test_each_episodes_ghosts_come_from_another_episode_at_least_as_long_but_the_longest():
    from depgraph.critic_mode import partners

    lengths = torch.tensor([5, 9, 2, 9, 7, 1])
    mask = (torch.arange(10)[None, :] < lengths[:, None]).float()
    other = partners(mask)
    assert (other != torch.arange(6)).all() and len(set(other.tolist())) >= 5
    longest = int(torch.argmax(lengths))
    assert all(lengths[other[b]] >= lengths[b] for b in range(6) if b != longest)


def test_fixed_ghosts_come_from_the_same_partner_whichever_batch_draws_it():
    # a real agent j is i's companion in every batch (ghosts="fixed"): the pair critics
    # learn such pairings by heart, and placebos whose ghosts are drawn afresh cannot
    buffer = EpisodeBuffer(6, 4, 2, 1, 2)
    lengths = torch.tensor([3, 1, 4, 2, 4, 2])
    obs = torch.arange(6.0)[:, None, None, None].expand(6, 5, 2, 1)
    mask = (torch.arange(4)[None, :] < lengths[:, None]).float()
    z = torch.zeros
    buffer.insert(EpisodeBatch(obs, z(6, 5, 2), z(6, 4, 2, dtype=torch.long), z(6, 4, 2), z(6, 4), mask))
    seen = {}
    for seed in range(20):
        drawn = buffer.sample(3, torch.Generator().manual_seed(seed))
        batch, partner = buffer.sample_with_partners(3, torch.Generator().manual_seed(seed))
        assert torch.equal(batch.obs, drawn.obs)  # the same draws as a plain sample
        assert partner.mask.shape == batch.mask.shape
        for episode, ghost in zip(batch.obs[:, 0, 0, 0].tolist(), partner.obs[:, 0, 0, 0].tolist()):
            assert ghost != episode and seen.setdefault(episode, ghost) == ghost
    assert len(seen) == 6 and sorted(seen.values()) == [float(k) for k in range(6)]


def test_the_pair_targets_stop_at_the_episodes_end_unless_told_to_bootstrap_through_it():
    # one episode of 2 steps ending in termination, 2 agents; the next value is 10 everywhere
    mask = torch.ones(1, 2)
    batch = EpisodeBatch(
        obs=torch.zeros(1, 3, 2, 1),
        state=torch.zeros(1, 3, 1),
        actions=torch.zeros(1, 2, 2, dtype=torch.long),
        rewards=torch.tensor([[[1.0, 2.0], [3.0, 4.0]]]),
        terminated=torch.tensor([[0.0, 1.0]]),
        mask=mask,
    )
    target = SimpleNamespace(
        pairs=torch.tensor([[0, 1], [1, 0]]), uniform_value=lambda x, g: torch.full((2, 2), 10.0)
    )
    run = SimpleNamespace(generator=None, config=SimpleNamespace(gamma=0.5))
    steps = Steps.of(mask)
    view = PairView(batch.obs, batch.actions, None, None)
    stop = pair_targets(run, target, batch, steps, view, "uniform")
    through = pair_targets(run, target, batch, steps, view, "uniform", stop_at_end=False)
    assert stop.tolist() == [[1 + 5.0, 3.0], [2 + 5.0, 4.0]]  # [pairs, steps]: the end cuts the bootstrap
    assert through.tolist() == [[1 + 5.0, 3 + 5.0], [2 + 5.0, 4 + 5.0]]


def test_otsus_classes_are_compared_by_their_geometric_means():
    assert class_ratio(np.array([1.0, 1.0, 10.0, 100.0]), 5.0) == pytest.approx(10**1.5)
    assert class_ratio(np.array([2.0, 3.0]), 1.0) == float("inf")  # nothing below the cut


def test_holm_adjusts_the_smallest_p_by_the_number_of_tests_and_keeps_the_order():
    p = np.array([[1.0, 0.01, 0.04], [0.03, 1.0, 0.5], [0.2, 0.011, 1.0]])
    adjusted = holm(p)
    # six tests, sorted 0.01, 0.011, 0.03, 0.04, 0.2, 0.5 -> x6, x5, x4, x3, x2, x1, running max
    assert adjusted[0, 1] == pytest.approx(0.06) and adjusted[2, 1] == pytest.approx(0.06)
    assert adjusted[1, 0] == pytest.approx(0.12) and adjusted[0, 2] == pytest.approx(0.12)
    assert adjusted[2, 0] == pytest.approx(0.4) and adjusted[1, 2] == pytest.approx(0.5)
    assert np.diag(adjusted).tolist() == [1.0, 1.0, 1.0]


def test_a_pair_no_world_informs_is_not_significant_and_a_few_moved_worlds_are():
    S, W, N = 50, 4, 2
    base = torch.ones(S, W, N)
    changed = base.clone()
    changed[:12, 0, 0] += 1.0  # exact copies: 12 worlds where a_j moved agent 0, none where noise did
    sums = PairSums(N)
    sums.add_tests(1, base, changed, base.clone(), A=2, repeats=2)
    evidence = evidence_from(sums, S)
    assert evidence.p[1, 1] == 1.0 and evidence.p[0, 1] < 1e-8  # 12 changed where noise changed none
    assert evidence.significant().tolist() == [[False, True], [False, False]]
    assert evidence.floor[0, 1] == 0.0  # nothing separates a copy from its repeat


@pytest.mark.parametrize("seed", [0, 1])
def test_carts_without_springs_give_no_edges_and_say_so(tmp_path, capsys, seed):
    out = tmp_path / "null"
    args = ["--env", "multi_cartpole", "--env-arg", "n_agents=4", "--env-arg", "spring_k=0"]
    main(["discover", *args, "--mode", "rollout", "--seed", str(seed), "--quiet", "--out", str(out)])
    said = capsys.readouterr().out
    summary = json.loads((out / "discovery.json").read_text())
    assert summary["edges"] == [] and summary["significance"]["significant_pairs"] == 0
    assert "0 edges at threshold" in said and "no dependency cleared the noise floor" in said
    assert summary["note"].startswith("no dependency cleared the noise floor")
    pairs = list(csv.DictReader(open(out / "pairs.csv")))
    assert len(pairs) == 12 and all(r["significant"] == "False" for r in pairs)
    # partitions from this discovery are the trivial ones: there is no structure to cluster
    main(["partition", "--from", str(out), "--top", "2", "--out", str(tmp_path / "parts")])
    parts = json.loads((tmp_path / "parts" / "partitions.json").read_text())
    assert {len(c["blocks"]) for c in parts["candidates"]} <= {1, 4}


def test_a_hallway_of_lone_walkers_depends_on_nothing_until_the_hold_back_rule_couples_them():
    lone = [[0], [1], [2], [3]]
    for hold_back, coupled in ((False, False), (True, True)):
        config = discover_config(
            {
                "env": "hallway",
                "env_args": {"groups": lone, "hold_back": hold_back},
                "mode": "rollout",
                "rollout_states": 1024,
            }
        )
        found = discover(config, show_progress=False)
        significant = found.evidence.significant(config.alpha)
        off = ~np.eye(4, dtype=bool)
        # arriving on another's step holds both back, so every walker moves every other's return
        assert significant[off].all() if coupled else not significant.any()
        # every pair alike: Otsu's cut would split one class; the graph is every significant pair
        _, graph, _ = discovered_graph(found.xi, config, found.evidence)
        assert graph.number_of_edges() == (6 if coupled else 0)
        assert (one_class(symmetrise(found.xi), config) is not None) == coupled


@pytest.mark.parametrize("ghosts", ["batch", "fixed"])
def test_critic_mode_on_carts_without_springs_gives_no_edges_against_its_placebo_critics(
    tmp_path, capsys, ghosts
):
    out = tmp_path / "null"
    args = [
        "--env",
        "multi_cartpole",
        "--env-arg",
        "n_agents=3",
        "--env-arg",
        "spring_k=0",
        "--set",
        f"ghosts={ghosts}",
    ]
    main(["discover", *args, "--steps", "12000", "--quiet", "--out", str(out)])
    summary = json.loads((out / "discovery.json").read_text())
    assert summary["edges"] == [] and summary["significance"]["significant_pairs"] == 0
    assert "placebo" in summary["significance"]["test"] and summary["env_steps"] >= 12000
    assert f"{summary['env_steps']:,} env steps" in summary["significance"]["scope"]
    assert "no dependency cleared the noise floor" in capsys.readouterr().out
    pairs = list(csv.DictReader(open(out / "pairs.csv")))
    assert len(pairs) == 6 and all(float(r["floor"]) > 0 and r["z"] for r in pairs)


def test_the_line_of_carts_keeps_its_edges_each_with_its_floor_and_test(tmp_path):
    config = discover_config({"env": "multi_cartpole", "env_args": {"n_agents": 6}, "mode": "rollout"})
    found = discover(config, show_progress=False)
    from depgraph.report import write_discovery
    from locfacmac.envs import make_env

    summary = write_discovery(tmp_path, config, found, make_env("multi_cartpole").true_graph())
    assert summary["edges"] == [[i, i + 1] for i in range(5)] and summary["recovery"]["f1"] == 1.0
    significant = found.evidence.significant(config.alpha)
    assert all(significant[i, i + 1] and significant[i + 1, i] for i in range(5))
    rows = list(csv.DictReader(open(tmp_path / "edges.csv")))
    assert [(r["source"], r["target"]) for r in rows] == [(str(i), str(i + 1)) for i in range(5)]
    assert all(float(r["p_holm"]) <= 0.05 and float(r["floor"]) < float(r["weight"]) for r in rows)
    relative = found.evidence.relative(found.raw)
    assert (relative >= 0).all() and relative[0, 1] > 0


def test_the_paper_hallways_groups_all_clear_the_noise_floor_at_its_rollout_defaults():
    from locfacmac.envs import make_env

    config = discover_config({"env": "hallway", "mode": "rollout"})
    found = discover(config, show_progress=False)
    _, graph, _ = discovered_graph(found.xi, config, found.evidence)
    truth = make_env("hallway").true_graph()
    assert sorted(tuple(sorted(e)) for e in graph.edges) == sorted(tuple(sorted(e)) for e in truth.edges)
