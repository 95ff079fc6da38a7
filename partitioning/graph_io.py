"""Reading dependency graphs written by this toolkit or by other tools.

Formats, chosen by extension: GraphML (``.graphml``), GEXF (``.gexf``), node-link JSON
(``.json``), an edge list (``.csv`` with a ``source,target[,weight]`` header; agents
in no edge are added when the number of agents is known), or an
adjacency matrix (``.npy``, or a square ``.csv``, optionally with agent labels on both
axes as in ``xi.csv``).  Node labels are agent indices; ``"3"`` and ``3`` are the same
agent.  Nonzero adjacency entries become edges weighted by the (symmetrised, max) value.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import networkx as nx
import numpy as np

from groundwork.matrices import square_matrix
from partitioning.errors import PartitionError
from partitioning.partition import check_graph_nodes

GRAPH_FORMATS = (".graphml", ".gexf", ".json", ".csv", ".npy")


def read_graph(path: str | Path, n_agents: int | None = None) -> nx.Graph:
    """The undirected graph in ``path``; its nodes must be the agents 0..n_agents-1 (or 0..N-1
    for its N nodes when ``n_agents`` is not given)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in GRAPH_FORMATS:
        raise PartitionError(
            f"{path}: unknown graph format {suffix!r}; expected one of {', '.join(GRAPH_FORMATS)}"
        )
    if not path.is_file():
        raise PartitionError(f"{path}: no such graph file")
    try:
        if suffix == ".graphml":
            graph = nx.read_graphml(path)
        elif suffix == ".gexf":
            graph = nx.read_gexf(path)
        elif suffix == ".json":
            graph = _read_node_link(path)
        elif suffix == ".npy":
            graph = graph_from_adjacency(np.load(path, allow_pickle=False), str(path))
        else:
            graph = _read_csv(path)
            if graph.graph.get("edge_list") and n_agents is not None:
                graph.add_nodes_from(
                    str(a) for a in range(n_agents)
                )  # an edge list cannot name isolated agents
    except PartitionError:
        raise
    except Exception as error:  # parsers raise many types; the user needs the file and the reason
        raise PartitionError(f"{path}: cannot read graph ({type(error).__name__}: {error})") from None
    graph = _integer_nodes(nx.Graph(graph), path)
    try:  # without n_agents, the graph's own node count: agents are 0..N-1 either way
        check_graph_nodes(graph, n_agents if n_agents is not None else graph.number_of_nodes())
    except PartitionError as error:
        raise PartitionError(f"{path}: {error}") from None
    return graph


def graph_from_adjacency(matrix: np.ndarray, where: str = "adjacency") -> nx.Graph:
    """Nodes 0..N-1, an edge (i, j) weighted max(A_ij, A_ji) wherever that is nonzero."""
    a = square_matrix(matrix, f"{where}: an adjacency matrix", PartitionError)
    if not np.isfinite(a).all():
        raise PartitionError(f"{where}: the adjacency matrix holds NaN or infinite values")
    n = a.shape[0]
    weights = np.maximum(a, a.T)
    graph = nx.Graph()
    graph.add_nodes_from(range(n))
    rows, cols = np.nonzero(np.triu(weights, 1))
    graph.add_weighted_edges_from((int(i), int(j), float(weights[i, j])) for i, j in zip(rows, cols))
    return graph


def _read_node_link(path: Path) -> nx.Graph:
    data = json.loads(path.read_text())
    if not isinstance(data, dict) or "nodes" not in data:
        raise PartitionError(f"{path}: a node-link JSON graph needs a 'nodes' list")
    return nx.node_link_graph(data, edges="links" if "links" in data else "edges")


def _read_csv(path: Path) -> nx.Graph:
    with path.open(newline="") as handle:
        rows = [row for row in csv.reader(handle) if row]
    if not rows:
        raise PartitionError(f"{path}: the CSV file is empty")
    header = [cell.strip().lower() for cell in rows[0]]
    if "source" in header and "target" in header:
        s, t = header.index("source"), header.index("target")
        w = header.index("weight") if "weight" in header else None
        graph = nx.Graph(edge_list=True)
        for row in rows[1:]:
            graph.add_edge(
                row[s].strip(), row[t].strip(), **({"weight": float(row[w])} if w is not None else {})
            )
        return graph
    return graph_from_adjacency(_matrix_rows(rows), str(path))


def read_matrix(path: str | Path) -> np.ndarray:
    """A square matrix (such as xi) from ``.npy`` or a ``.csv``, labelled on both axes or not."""
    path = Path(path)
    if path.suffix.lower() not in (".npy", ".csv"):
        raise PartitionError(f"{path}: a matrix file is .npy or .csv, got {path.suffix!r}")
    if not path.is_file():
        raise PartitionError(f"{path}: no such file")
    try:
        if path.suffix.lower() == ".npy":
            matrix = np.asarray(np.load(path, allow_pickle=False), dtype=float)
        else:
            with path.open(newline="") as handle:
                matrix = _matrix_rows([row for row in csv.reader(handle) if row])
    except Exception as error:  # parsers raise many types; the user needs the file and the reason
        raise PartitionError(f"{path}: cannot read matrix ({type(error).__name__}: {error})") from None
    return square_matrix(matrix, f"{path}: the matrix", PartitionError)


def _matrix_rows(rows: list[list[str]]) -> np.ndarray:
    labelled = not _is_number(rows[0][0])
    body = [row[1:] for row in rows[1:]] if labelled else rows
    return np.array([[float(x) for x in row] for row in body])


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _integer_nodes(graph: nx.Graph, path: Path) -> nx.Graph:
    mapping = {}
    for node in graph.nodes:
        try:
            mapping[node] = int(str(node).strip())
        except ValueError:
            raise PartitionError(f"{path}: graph node {node!r} is not an agent index") from None
    return nx.relabel_nodes(graph, mapping)
