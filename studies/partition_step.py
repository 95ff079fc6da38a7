"""The partition step of the pipeline: from a graph, a xi matrix or a discover output to
``partitions.json``, one drawing per top candidate and ``tradeoff.png``.

``locfac partition`` and a study's per-env partition step both call these.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import networkx as nx
import numpy as np

from depgraph.exports import load_graph
from depgraph.graph import Threshold, check_xi, symmetrise, threshold_graph
from partitioning.candidates import Candidate, propose
from partitioning.figures import draw_candidate, draw_tradeoff
from partitioning.graph_io import read_matrix
from partitioning.partitions_file import FILE, write_partitions_file
from partitioning.proposers import affinity_of


def partition_inputs(
    graph: str | None = None, xi: str | None = None, from_dir: str | None = None
) -> tuple[np.ndarray, nx.Graph]:
    """The affinity to cluster and the graph kappa hops are counted on, from exactly one source."""
    if graph:
        hops = load_graph(graph)
        return affinity_of(hops), hops
    path = Path(from_dir) / "xi.npy" if from_dir else Path(xi)
    matrix = check_xi(read_matrix(path), str(path))
    affinity = affinity_of(symmetrise(matrix))
    # kappa hops run on the dependency graph, not on the dense xi
    found = Path(from_dir) / "graph.graphml" if from_dir else None
    if found is not None and found.is_file():
        hops = load_graph(found, matrix.shape[0])
        if not hops.number_of_edges():  # discovery found no dependency: xi holds noise, no structure
            affinity = np.zeros_like(affinity)
        return affinity, hops
    return affinity, threshold_graph(affinity, Threshold.parse("otsu"))[0]


def write_partitions(
    affinity: np.ndarray,
    hops: nx.Graph,
    out: str | Path,
    *,
    kappa: int = 1,
    methods: Sequence[str] | None = None,
    k_range: Sequence[int] | None = None,
    max_block_size: int | None = None,
    seed: int = 0,
    top: int = 3,
) -> list[Candidate]:
    """Propose, score and rank candidates; write ``partitions.json`` (best first) and figures."""
    candidates = propose(
        affinity,
        methods=methods,
        kappa=kappa,
        k_range=k_range,
        max_block_size=max_block_size,
        seed=seed,
        hop_graph=hops,
    )
    out = Path(out)
    write_partitions_file(out / FILE, candidates, n_agents=affinity.shape[0], kappa=kappa)
    for rank, candidate in enumerate(candidates[:top]):
        draw_candidate(
            affinity,
            candidate,
            out / f"candidate_{rank}.png",
            f"candidate {rank}: {', '.join(candidate.methods)}",
        )
    draw_tradeoff(candidates, out / "tradeoff.png")
    return candidates
