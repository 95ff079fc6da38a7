"""Reading dependency graphs in the formats other tools write."""

import json

import networkx as nx
import numpy as np
import pytest

from partitioning import PartitionError
from partitioning.graph_io import graph_from_adjacency, read_graph


def weighted_line(n=4):
    graph = nx.Graph()
    graph.add_nodes_from(range(n))
    graph.add_weighted_edges_from((i, i + 1, 0.5 + i) for i in range(n - 1))
    return graph


def same(a, b):
    assert sorted(a.nodes) == sorted(b.nodes)
    assert {frozenset(e): w for *e, w in a.edges(data="weight")} == {
        frozenset(e): w for *e, w in b.edges(data="weight")
    }


def test_graphml_gexf_and_node_link_json_round_trip(tmp_path):
    graph = weighted_line()
    nx.write_graphml(graph, tmp_path / "g.graphml")
    nx.write_gexf(graph, tmp_path / "g.gexf")
    (tmp_path / "g.json").write_text(json.dumps(nx.node_link_data(graph, edges="links")))
    for name in ("g.graphml", "g.gexf", "g.json"):
        same(read_graph(tmp_path / name, 4), graph)


def test_edge_list_csv_adds_isolated_agents_when_the_count_is_known(tmp_path):
    (tmp_path / "e.csv").write_text("source,target,weight\n0,1,0.5\n1,2,1.5\n")
    graph = read_graph(tmp_path / "e.csv", 5)
    assert sorted(graph.nodes) == [0, 1, 2, 3, 4] and graph[1][2]["weight"] == 1.5


def test_adjacency_npy_and_labelled_csv(tmp_path):
    a = nx.to_numpy_array(weighted_line(), nodelist=range(4))
    np.save(tmp_path / "a.npy", a)
    same(read_graph(tmp_path / "a.npy", 4), weighted_line())
    labels = ",".join(f"agent_{i}" for i in range(4))
    rows = "\n".join(f"agent_{i}," + ",".join(str(x) for x in a[i]) for i in range(4))
    (tmp_path / "a.csv").write_text(f",{labels}\n{rows}\n")
    same(read_graph(tmp_path / "a.csv", 4), weighted_line())


def test_an_asymmetric_adjacency_takes_the_larger_weight():
    graph = graph_from_adjacency(np.array([[0, 0.2, 0], [0.7, 0, 0], [0, 0, 0]]))
    assert graph[0][1]["weight"] == 0.7 and graph.number_of_edges() == 1 and 2 in graph


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("g.txt", "", "unknown graph format '.txt'"),
        ("g.graphml", "<not xml", "cannot read graph"),
        ("g.json", "[1, 2]", "node-link JSON graph needs a 'nodes' list"),
        ("g.csv", "0,1\n1,0,1\n", "cannot read graph"),
        ("g.csv", "source,target\nfoo,1\n", "graph node 'foo' is not an agent index"),
        ("g.csv", "0,nan\nnan,0\n", "NaN or infinite"),
        ("g.csv", "0,1,0\n1,0,1\n", "must be square"),
    ],
)
def test_unreadable_graphs_name_the_file_and_the_reason(tmp_path, name, text, message):
    (tmp_path / name).write_text(text)
    with pytest.raises(PartitionError) as error:
        read_graph(tmp_path / name)
    assert str(tmp_path / name) in str(error.value) and message in str(error.value)


def test_nodes_must_be_the_agents(tmp_path):
    nx.write_graphml(weighted_line(3), tmp_path / "g.graphml")
    with pytest.raises(PartitionError, match=r"missing agents \[3\]"):
        read_graph(tmp_path / "g.graphml", 4)
    with pytest.raises(PartitionError, match="no such graph file"):
        read_graph(tmp_path / "none.graphml")
