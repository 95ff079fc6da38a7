"""xi -> graph: symmetrisation, every threshold rule, recovery scores and lossless exports."""

import math

import networkx as nx
import numpy as np
import pytest

from depgraph.exports import edge_index, labelled_csv, load_graph, write_exports
from depgraph.graph import Threshold, check_xi, recovery, symmetrise, threshold_graph
from partitioning import PartitionError


def planted_xi(n=6, seed=0, strong=1.0, weak=0.01):
    """A line graph's pairs get ``strong`` (times noise), the rest ``weak`` (times noise)."""
    rng = np.random.default_rng(seed)
    xi = weak * rng.uniform(0.5, 2.0, (n, n))
    for i in range(n - 1):
        xi[i, i + 1] = strong * rng.uniform(0.5, 2.0)
        xi[i + 1, i] = strong * rng.uniform(0.5, 2.0)
    np.fill_diagonal(xi, 0)
    return xi


def edges(graph):
    return sorted(tuple(sorted(e)) for e in graph.edges)


def test_symmetrise_rules():
    xi = np.array([[0, 1.0, 0.2], [3.0, 0, 0], [0.4, 0, 0]])
    assert symmetrise(xi, "max")[0, 1] == 3.0 and symmetrise(xi, "min")[0, 1] == 1.0
    assert symmetrise(xi, "mean")[0, 2] == pytest.approx(0.3)
    assert np.allclose(symmetrise(xi), symmetrise(xi).T) and np.all(np.diag(symmetrise(xi)) == 0)
    with pytest.raises(PartitionError, match="symmetrise rule must be one of max, mean, min"):
        symmetrise(xi, "sum")


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("rule", ["otsu", "gap"])
def test_data_driven_thresholds_recover_a_planted_line(seed, rule):
    sym = symmetrise(planted_xi(seed=seed))
    graph, used = threshold_graph(sym, Threshold.parse(rule))
    assert edges(graph) == [(i, i + 1) for i in range(5)]
    assert 0.02 < used < 0.5


def test_number_quantile_and_topk_thresholds():
    sym = symmetrise(planted_xi())
    assert edges(threshold_graph(sym, Threshold.parse("0.1"))[0]) == [(i, i + 1) for i in range(5)]
    everything, _ = threshold_graph(sym, Threshold.parse("quantile:0"))
    assert everything.number_of_edges() == 15
    top, used = threshold_graph(sym, Threshold.parse("quantile:0.9"))
    assert top.number_of_edges() == 2 and used == pytest.approx(np.quantile(sym[np.triu_indices(6, 1)], 0.9))
    one, _ = threshold_graph(sym, Threshold.parse("topk:1"))
    # every agent keeps its strongest partner, a neighbour on the line
    assert all(abs(u - v) == 1 for u, v in one.edges) and all(one.degree[i] >= 1 for i in range(6))
    assert threshold_graph(sym, Threshold.parse("topk:2"))[0].number_of_edges() >= 5
    weights = nx.get_edge_attributes(one, "weight")
    assert all(weights[e] == sym[e] for e in weights)


@pytest.mark.parametrize("text", ["quantile:1.5", "topk:0", "topk:1.5", "sometimes", "nan", "inf"])
def test_bad_thresholds(text):
    with pytest.raises(PartitionError, match="expected a number, quantile:Q"):
        Threshold.parse(text)


@pytest.mark.parametrize(
    ("matrix", "message"),
    [
        (np.zeros((2, 3)), "must be square"),
        (np.array([[0, np.nan], [1, 0]]), "NaN or infinite values (first at row 0, column 1)"),
        (np.array([[0, -1.0], [1, 0]]), "must be non-negative"),
        (np.zeros((1, 1)), "at least 2 agents"),
    ],
)
def test_bad_xi(matrix, message):
    with pytest.raises(PartitionError) as error:
        check_xi(matrix)
    assert message in str(error.value)


def test_row_normalisation_puts_loud_and_quiet_rows_on_one_scale():
    from depgraph.discovery import normalised

    # two groups {0, 1} and {2, 3}; the second's values are 1000 times smaller, as on the
    # hallway where a 3-agent group scores far less often, and one row is all zero
    xi = np.array([[0, 2e-3, 4e-4, 4e-4], [2e-3, 0, 4e-4, 4e-4], [1e-7, 1e-7, 0, 2e-6], [0, 0, 0, 0]])
    truth = nx.Graph([(0, 1), (2, 3)])
    raw = symmetrise(xi)
    scaled = normalised(xi, "row")
    assert np.allclose(scaled.max(1), [1, 1, 1, 0]) and np.allclose(scaled[2], [0.05, 0.05, 0, 1])
    assert normalised(xi, "none") is xi
    assert recovery(raw, threshold_graph(raw, Threshold.parse("otsu"))[0], truth)["roc_auc"] < 1
    sym = symmetrise(scaled)
    assert edges(threshold_graph(sym, Threshold.parse("otsu"))[0]) == [(0, 1), (2, 3)]
    assert recovery(sym, threshold_graph(sym, Threshold.parse("otsu"))[0], truth)["roc_auc"] == 1.0


def test_recovery_scores_against_the_truth():
    sym = symmetrise(planted_xi())
    truth = nx.path_graph(6)
    found, _ = threshold_graph(sym, Threshold.parse("otsu"))
    assert recovery(sym, found, truth) == {"precision": 1.0, "recall": 1.0, "f1": 1.0, "roc_auc": 1.0}
    half = nx.Graph([(0, 1), (0, 5)])
    half.add_nodes_from(range(6))
    r = recovery(sym, half, truth)
    assert (r["precision"], r["recall"]) == (0.5, 0.2) and r["f1"] == pytest.approx(2 * 1 / (2 + 5))
    assert math.isnan(recovery(sym, found, nx.empty_graph(6))["roc_auc"])


def test_every_export_reads_back_to_the_same_graph(tmp_path):
    xi = planted_xi()
    graph, _ = threshold_graph(symmetrise(xi), Threshold.parse("otsu"))
    paths = write_exports(tmp_path, xi, graph)
    assert np.array_equal(np.load(paths["xi.npy"]), xi)
    for name in ("graph.graphml", "graph.json", "edges.csv", "adjacency.csv", "edge_index.pt"):
        back = load_graph(paths[name], 6)
        assert edges(back) == edges(graph), name
        exact = name != "edge_index.pt"  # float32 there, as PyTorch Geometric wants
        assert all(
            back[u][v]["weight"]
            == (graph[u][v]["weight"] if exact else pytest.approx(graph[u][v]["weight"], 1e-6))
            for u, v in graph.edges
        ), name
    xi_back = load_graph(paths["xi.csv"], 6)  # a labelled matrix reads as the complete weighted graph
    assert xi_back[0][1]["weight"] == max(xi[0, 1], xi[1, 0])
    with pytest.raises(PartitionError, match="graph nodes must be the agents 0..6"):
        load_graph(paths["edge_index.pt"], 7)


def test_edge_index_is_coalesced_float32_and_feeds_pytorch_geometric():
    import torch

    graph = nx.Graph()
    graph.add_nodes_from(range(5))
    graph.add_weighted_edges_from([(3, 1, 0.5), (0, 4, 2.0), (1, 0, 1.5)])
    data = edge_index(graph)
    index, weight = data["edge_index"], data["edge_weight"]
    assert weight.dtype == torch.float32 and index.dtype == torch.long
    pairs = list(zip(index[0].tolist(), index[1].tolist()))
    assert pairs == sorted(set(pairs)) and len(pairs) == 6  # both directions, sorted, each once
    assert dict(zip(pairs, weight.tolist()))[(4, 0)] == 2.0
    adjacency = labelled_csv(np.eye(2)).splitlines()  # integer agents, as in every other export
    assert adjacency[0] == ",0,1" and adjacency[1].startswith("0,")
    geometric = pytest.importorskip("torch_geometric")  # the test extra installs it
    from torch_geometric.nn import GCNConv, GraphConv

    x = torch.randn(5, 3)
    graph_data = geometric.data.Data(x=x, edge_index=index, edge_weight=weight)
    assert graph_data.is_coalesced()
    for layer in (GCNConv(3, 4), GraphConv(3, 4)):
        out = layer(x, index, weight)
        assert out.shape == (5, 4) and out.dtype == torch.float32
