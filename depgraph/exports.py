"""Writing a discovered xi matrix and graph in formats other tools read, and reading graphs back.

Written (each atomically): ``xi.npy``; ``xi.csv`` and ``adjacency.csv`` (agent labels on
both axes); ``graph.graphml``; ``graph.json`` (networkx node-link); ``edges.csv``
(``source,target,weight``); ``edge_index.pt``, PyTorch-Geometric style: ``{"edge_index":
LongTensor [2, 2E]`` with both directions of every edge, coalesced, ``"edge_weight":
float32 [2E], "num_nodes": N}``.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import networkx as nx
import numpy as np
import torch

from groundwork import jsonfile
from groundwork.files import atomic_path, write_text
from groundwork.tables import csv_text
from partitioning import PartitionError
from partitioning.graph_io import graph_from_adjacency, read_graph


def agent_labels(n: int) -> list[str]:
    """Agents are integers in every export, as in graph.graphml, graph.json and edges.csv."""
    return [str(i) for i in range(n)]


def labelled_csv(matrix: np.ndarray) -> str:
    labels = agent_labels(matrix.shape[0])
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["", *labels])
    for label, row in zip(labels, matrix):
        writer.writerow([label, *(repr(float(x)) for x in row)])
    return out.getvalue()


def write_npy(path: Path, array: np.ndarray) -> Path:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            np.save(handle, array)
    return path


def write_exports(
    out: str | Path, xi: np.ndarray, graph: nx.Graph, edge_columns: dict[tuple[int, int], dict] | None = None
) -> dict[str, Path]:
    """Every export of ``xi`` and ``graph`` into ``out``; returns name -> path.
    ``edge_columns`` adds columns to ``edges.csv`` (an edge's noise floor and test)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    n = xi.shape[0]
    paths = {}
    paths["xi.npy"] = write_npy(out / "xi.npy", xi)
    paths["xi.csv"] = write_text(out / "xi.csv", labelled_csv(xi))
    adjacency = nx.to_numpy_array(graph, nodelist=range(n), weight="weight")
    paths["adjacency.csv"] = write_text(out / "adjacency.csv", labelled_csv(adjacency))
    with atomic_path(out / "graph.graphml") as tmp:
        nx.write_graphml(graph, tmp)
    paths["graph.graphml"] = out / "graph.graphml"
    data = nx.node_link_data(graph, edges="edges")
    paths["graph.json"] = write_text(out / "graph.json", jsonfile.dumps(data))
    rows = [
        {"source": u, "target": v, "weight": repr(float(w)), **(edge_columns or {}).get((u, v), {})}  # exact
        for u, v, w in sorted((min(a, b), max(a, b), w) for a, b, w in graph.edges(data="weight"))
    ]
    extra = list(dict.fromkeys(k for row in rows for k in row if k not in ("source", "target", "weight")))
    paths["edges.csv"] = write_text(out / "edges.csv", csv_text(rows, ("source", "target", "weight", *extra)))
    with atomic_path(out / "edge_index.pt") as tmp:
        torch.save(edge_index(graph), tmp)
    paths["edge_index.pt"] = out / "edge_index.pt"
    return paths


def edge_index(graph: nx.Graph) -> dict[str, object]:
    """PyTorch Geometric's layout: both directions of every undirected edge, coalesced (sorted
    by source, then target, each once) and float32 weights, as ``GCNConv`` and ``GraphConv``
    expect beside float32 features."""
    directed = sorted(
        (a, b, w)
        for u, v, w in graph.edges(data="weight", default=1.0)
        for a, b in ((int(u), int(v)), (int(v), int(u)))
    )
    return {
        "edge_index": torch.tensor(
            [[a for a, _, _ in directed], [b for _, b, _ in directed]], dtype=torch.long
        ).view(2, -1),
        "edge_weight": torch.tensor([float(w) for *_, w in directed], dtype=torch.float32),
        "num_nodes": graph.number_of_nodes(),
    }


def load_graph(path: str | Path, n_agents: int | None = None) -> nx.Graph:
    """A dependency graph from any format the exports use or other tools write (GraphML,
    GEXF, node-link JSON, edge-list CSV, adjacency ``.npy``/``.csv``, ``edge_index.pt``);
    with ``n_agents``, its nodes must be the agents 0..n_agents-1."""
    path = Path(path)
    if path.suffix.lower() != ".pt":
        return read_graph(path, n_agents)
    try:
        data = torch.load(path, weights_only=True)
        index, weight, n = data["edge_index"], data.get("edge_weight"), int(data["num_nodes"])
    except Exception as error:  # a foreign or truncated file
        raise PartitionError(f"{path}: not an edge_index file ({type(error).__name__})") from None
    matrix = np.zeros((n, n))
    w = weight.tolist() if weight is not None else [1.0] * index.shape[1]
    for (u, v), value in zip(index.t().tolist(), w):
        matrix[u, v] = value
    graph = graph_from_adjacency(matrix, str(path))
    if n_agents is not None and n != n_agents:
        raise PartitionError(f"{path}: graph nodes must be the agents 0..{n_agents - 1}: it has {n} nodes")
    return graph
