"""The Partition type and kappa-hop neighbourhoods against hand-computed sets."""

import networkx as nx
import pytest
from hypothesis import given
from hypothesis import strategies as st

from partitioning import Partition, PartitionError, kappa_hop_neighbourhood


def test_blocks_are_sorted_tuples_in_a_canonical_order():
    p = Partition([[4, 2], [0], [3, 1]])
    assert p.blocks == ((0,), (1, 3), (2, 4)) and p.n_agents == 5 and len(p) == 3
    assert p == Partition([(1, 3), (4, 2), (0,)], n_agents=5)
    assert p.block_of() == (0, 1, 2, 1, 2)


@pytest.mark.parametrize(
    "blocks, n, message",
    [
        ([[0, 1], [1, 2]], 3, "overlap: agents [1]"),
        ([[0, 1], [3]], 4, "misses agents [2]"),
        ([[0, 1], [2, 5]], 3, "agents [5] that do not exist"),
        ([[0, 1], []], 2, "block is empty"),
        ([], 2, "at least one block"),
        ([[0, "a"]], 2, "integer agent indices"),
        ([[0, 1]], 0, "n_agents must be a positive integer"),
    ],
)
def test_invalid_partitions_name_the_agents(blocks, n, message):
    with pytest.raises(PartitionError) as error:
        Partition(blocks, n_agents=n)
    assert message in str(error.value)


@given(st.permutations(list(range(9))), st.lists(st.integers(1, 9), min_size=1, max_size=9))
def test_json_round_trip(order, cuts):
    blocks, start = [], 0
    for cut in cuts:
        if start >= 9:
            break
        blocks.append(order[start : start + cut])
        start += cut
    if start < 9:
        blocks.append(order[start:])
    p = Partition(blocks, 9)
    assert Partition.from_json(p.to_json()) == p


def test_named_partitions():
    assert Partition.single(3).blocks == ((0, 1, 2),)
    assert Partition.singletons(3).blocks == ((0,), (1,), (2,))
    graph = nx.Graph([(0, 1), (2, 3)])
    graph.add_node(4)
    assert Partition.from_graph_components(graph).blocks == ((0, 1), (2, 3), (4,))


def test_neighbourhoods_on_a_line():
    line = nx.path_graph(6)
    p = Partition([[0, 1], [2, 3], [4, 5]])
    assert p.neighbourhoods(line, 0) == ((0, 1), (2, 3), (4, 5))
    assert p.neighbourhoods(line, 1) == ((0, 1, 2), (1, 2, 3, 4), (3, 4, 5))
    assert p.neighbourhoods(line, 2) == ((0, 1, 2, 3), (0, 1, 2, 3, 4, 5), (2, 3, 4, 5))


def test_neighbourhoods_on_a_grid():
    grid = nx.convert_node_labels_to_integers(nx.grid_2d_graph(3, 3), ordering="sorted")
    # 0 1 2 / 3 4 5 / 6 7 8
    assert kappa_hop_neighbourhood(grid, [0], 1) == (0, 1, 3)
    assert kappa_hop_neighbourhood(grid, [0], 2) == (0, 1, 2, 3, 4, 6)
    assert kappa_hop_neighbourhood(grid, [4], 1) == (1, 3, 4, 5, 7)
    assert kappa_hop_neighbourhood(grid, [0, 8], 1) == (0, 1, 3, 5, 7, 8)


def test_neighbourhoods_on_a_clique_and_weighted_edges_count_as_one_hop():
    clique = nx.complete_graph(5)
    assert kappa_hop_neighbourhood(clique, [2], 1) == (0, 1, 2, 3, 4)
    weighted = nx.Graph()
    weighted.add_weighted_edges_from([(0, 1, 7.5), (1, 2, 0.01)])
    assert kappa_hop_neighbourhood(weighted, [0], 1) == (0, 1)


def test_graph_nodes_must_be_the_agents_and_kappa_non_negative():
    p = Partition.singletons(3)
    with pytest.raises(PartitionError, match=r"unknown nodes \[7\]"):
        p.neighbourhoods(nx.Graph([(0, 1), (2, 7)]), 1)
    with pytest.raises(PartitionError, match=r"missing agents \[2\]"):
        p.neighbourhoods(nx.Graph([(0, 1)]), 1)
    with pytest.raises(PartitionError, match="kappa must be a non-negative integer"):
        p.neighbourhoods(nx.path_graph(3), -1)


def test_from_json_errors():
    with pytest.raises(PartitionError, match="malformed"):
        Partition.from_json("[[0, 1]")
    assert Partition.from_json("[[1], [0]]") == Partition.singletons(2)
