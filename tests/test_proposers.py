"""Candidate partitions: planted blocks are found and ranked first; every proposer on odd graphs."""

import networkx as nx
import numpy as np
import pytest
from sklearn.metrics import adjusted_rand_score

from partitioning import Partition, PartitionError
from partitioning.candidates import propose
from partitioning.proposers import PROPOSERS


def planted(sizes, noise, seed):
    """Affinity 1 (times noise) inside planted blocks, ``noise`` (times noise) across."""
    rng = np.random.default_rng(seed)
    n = sum(sizes)
    labels = np.repeat(np.arange(len(sizes)), sizes)
    a = np.where(labels[:, None] == labels[None, :], 1.0, noise) * rng.uniform(0.5, 1.5, (n, n))
    a = (a + a.T) / 2
    np.fill_diagonal(a, 0)
    return a, labels


def labels_of(partition):
    out = np.zeros(partition.n_agents, dtype=int)
    for k, block in enumerate(partition.blocks):
        out[list(block)] = k
    return out


@pytest.mark.parametrize("sizes", [(2, 2, 2, 3, 3), (5, 2, 8), (3, 9, 4, 2, 6)])
@pytest.mark.parametrize("noise", [0.01, 0.1])
@pytest.mark.parametrize("seed", [0, 1])
def test_the_planted_partition_ranks_first(sizes, noise, seed):
    a, labels = planted(sizes, noise, seed)
    best = propose(a, kappa=1)[0]
    assert adjusted_rand_score(labels, labels_of(best.partition)) == 1.0


def test_one_candidate_lists_every_method_that_found_it_and_scores_are_consistent():
    a, labels = planted((3, 3, 4), 0.01, 0)
    candidates = propose(a, kappa=0)
    partitions = [c.partition for c in candidates]
    assert len(partitions) == len(set(partitions))
    best = candidates[0]
    assert {"spectral", "modularity", "agglomerative"} <= set(best.methods)
    assert best.scores["n_blocks"] == 3 and best.scores["inside_share"] > 0.95
    assert best.scores["mixer_cost"] == 10  # kappa 0: each block's neighbourhood is itself
    single = next(c for c in candidates if len(c.partition) == 1)
    assert single.scores["inside_share"] == pytest.approx(1.0) and single.scores[
        "normalised_cut"
    ] == pytest.approx(0, abs=1e-9)
    assert best.scores["silhouette"] > 0.5 and single.scores["silhouette"] == 0


def test_kappa_one_neighbourhoods_and_mixer_cost_on_a_line():
    a = nx.to_numpy_array(nx.path_graph(6))
    c = next(c for c in propose(a, methods=["singletons"], kappa=1))
    assert [list(h) for h in c.neighbourhoods] == [[0, 1], [0, 1, 2], [1, 2, 3], [2, 3, 4], [3, 4, 5], [4, 5]]
    assert c.scores["mixer_cost"] == 16 and c.scores["largest_neighbourhood"] == 3


def test_max_block_size_applies_to_every_proposer():
    a, _ = planted((6, 2), 0.01, 0)
    for c in propose(a, max_block_size=3):
        assert max(len(b) for b in c.partition.blocks) <= 3


@pytest.mark.parametrize("name", list(PROPOSERS))
def test_every_proposer_on_a_disconnected_graph_and_on_one_agent(name):
    graph = nx.Graph([(0, 1), (2, 3)])
    graph.add_node(4)
    for candidate in propose(graph, methods=[name]):
        assert isinstance(candidate.partition, Partition) and candidate.partition.n_agents == 5
    one = propose(np.zeros((1, 1)), methods=[name])
    assert [c.partition.blocks for c in one] == [((0,),)]


def test_bad_input():
    with pytest.raises(
        PartitionError, match="unknown partition method 'kmeans'; valid methods are components"
    ):
        propose(np.ones((3, 3)), methods=["kmeans"])
    with pytest.raises(PartitionError, match="finite and non-negative"):
        propose(np.array([[0, np.nan], [np.nan, 0]]))
    with pytest.raises(PartitionError, match="kappa must be a non-negative integer"):
        propose(np.ones((3, 3)), kappa=-1)


def run_cli(argv):
    from studies.cli import main

    main(argv)


def test_locfac_partition_writes_ranked_candidates_pictures_and_the_tradeoff(tmp_path, capsys):
    a, labels = planted((3, 3, 2), 0.01, 0)
    np.save(tmp_path / "xi.npy", a)
    run_cli(["partition", "--xi", str(tmp_path / "xi.npy"), "--top", "2", "--out", str(tmp_path / "out")])
    import json

    data = json.loads((tmp_path / "out/partitions.json").read_text())
    assert data["n_agents"] == 8 and data["kappa"] == 1
    assert data["candidates"][0]["blocks"] == [[0, 1, 2], [3, 4, 5], [6, 7]]
    # hops run on the Otsu-thresholded graph: the planted blocks do not touch
    assert data["candidates"][0]["neighbourhoods"] == [[0, 1, 2], [3, 4, 5], [6, 7]]
    assert {"scores", "methods"} <= set(data["candidates"][0])
    for name in ("candidate_0.png", "candidate_1.png", "tradeoff.png"):
        assert (tmp_path / "out" / name).read_bytes()[:4] == b"\x89PNG"
    assert not (tmp_path / "out/candidate_2.png").exists()
    assert "best: [[0, 1, 2], [3, 4, 5], [6, 7]]" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: None, "no such file"),
        (lambda p: np.save(p, np.array([[0, np.nan], [1, 0]])), "xi holds NaN or infinite values"),
        (lambda p: np.save(p, np.zeros((2, 3))), "must be square"),
    ],
)
def test_locfac_partition_bad_input(tmp_path, capsys, make, message):
    make(tmp_path / "xi.npy")
    with pytest.raises(SystemExit) as exit_:
        run_cli(["partition", "--xi", str(tmp_path / "xi.npy"), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_modularity_score_equals_networkx():
    from partitioning.candidates import score

    rng = np.random.default_rng(0)
    a = rng.uniform(0, 1, (7, 7))
    a = (a + a.T) / 2
    np.fill_diagonal(a, 0)
    p = Partition([[0, 1, 2], [3, 4], [5, 6]])
    expected = nx.community.modularity(nx.from_numpy_array(a), [set(b) for b in p.blocks], weight="weight")
    assert score(p, a, 1)[0]["modularity"] == pytest.approx(expected)


def test_a_real_hallway_xi_puts_the_group_partition_in_the_top_three():
    """``tests/fixtures/hallway_3groups_xi.csv`` is the xi.csv written by
    ``locfac discover --env hallway --env-arg 'groups=[[0,1],[2,3],[4,5,6]]' --env-arg chain_length=2
    --env-arg episode_limit=30 --steps 15000 --num-envs 4 --seed 0`` (2026-12-13, 121 s)."""
    from pathlib import Path

    from depgraph.graph import Threshold, symmetrise, threshold_graph
    from partitioning.graph_io import read_matrix

    xi = read_matrix(Path(__file__).parent / "fixtures" / "hallway_3groups_xi.csv")
    affinity = symmetrise(xi)
    hops = threshold_graph(affinity, Threshold.parse("otsu"))[0]
    top = [c.partition for c in propose(affinity, kappa=1, hop_graph=hops)[:3]]
    assert Partition([[0, 1], [2, 3], [4, 5, 6]]) in top
