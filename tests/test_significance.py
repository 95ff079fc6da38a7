"""Discovery's noise floor: a repeated copy that measures the env's own noise, a sign test
of each pair against it with Holm's correction, and "no dependency found" as an answer on
tasks where nothing depends on anything."""

import csv
import json

import numpy as np
import pytest
import torch

from depgraph.discovery import discover, discover_config
from depgraph.significance import PairSums, evidence_from, holm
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
    assert evidence.significant()[1, 2] and evidence.moved[1, 2] > 0.6
    assert evidence.floor[0, 2] == pytest.approx(0.5 * 0.01 / 2, rel=0.15)  # (A-1)/A x sigma^2 / repeats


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
    from depgraph.report import discovered_graph
    from locfacmac.envs import make_env

    config = discover_config({"env": "hallway", "mode": "rollout"})
    found = discover(config, show_progress=False)
    _, graph, _ = discovered_graph(found.xi, config, found.evidence)
    truth = make_env("hallway").true_graph()
    assert sorted(tuple(sorted(e)) for e in graph.edges) == sorted(tuple(sorted(e)) for e in truth.edges)
