"""Candidate partitions from a dependency graph or a xi affinity matrix.

Every proposer has scikit-learn's shape: parameters in ``__init__``, and
``fit(affinity)`` returning the list of partitions it proposes (``self.partitions_``
too).  ``affinity`` is a symmetric non-negative matrix ``[N, N]`` (symmetrised xi, or a
graph's weighted adjacency; see :func:`affinity_of`).  ``max_block_size`` (a compute
budget: the largest mixer input) applies to every proposer: a block above it is split
by recursive spectral bisection of its own affinity.
"""

from __future__ import annotations

from collections.abc import Sequence

import networkx as nx
import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.spatial.distance import squareform
from sklearn.cluster import SpectralClustering

from groundwork.matrices import square_matrix
from partitioning.errors import PartitionError
from partitioning.partition import Partition, check_graph_nodes


def affinity_of(graph_or_matrix: nx.Graph | np.ndarray) -> np.ndarray:
    """A symmetric, non-negative ``[N, N]`` affinity with a zero diagonal."""
    if isinstance(graph_or_matrix, nx.Graph):
        n = graph_or_matrix.number_of_nodes()
        check_graph_nodes(graph_or_matrix, n)
        a = nx.to_numpy_array(graph_or_matrix, nodelist=range(n), weight="weight")
    else:
        a = graph_or_matrix
    a = square_matrix(a, "an affinity", PartitionError)
    if a.shape[0] == 0:
        raise PartitionError("an affinity must not be empty")
    if not np.isfinite(a).all() or (a < 0).any():
        raise PartitionError("an affinity must be finite and non-negative")
    a = np.maximum(a, a.T)
    np.fill_diagonal(a, 0.0)
    return a


class _Proposer:
    name = "proposer"

    def __init__(self, max_block_size: int | None = None) -> None:
        self.max_block_size = max_block_size

    def fit(self, affinity: nx.Graph | np.ndarray) -> list[Partition]:
        a = affinity_of(affinity)
        found = [split_large(p, a, self.max_block_size) for p in self._propose(a)]
        self.partitions_ = list(dict.fromkeys(found))  # distinct, first-found order
        return self.partitions_

    def _propose(self, a: np.ndarray) -> list[Partition]:
        raise NotImplementedError


class SingleBlock(_Proposer):
    """One block of every agent (QMIX, FACMAC)."""

    name = "single"

    def _propose(self, a: np.ndarray) -> list[Partition]:
        return [Partition.single(a.shape[0])]


class Singletons(_Proposer):
    """One block per agent."""

    name = "singletons"

    def _propose(self, a: np.ndarray) -> list[Partition]:
        return [Partition.singletons(a.shape[0])]


class Components(_Proposer):
    """Connected components of the graph of the nonzero affinities."""

    name = "components"

    def _propose(self, a: np.ndarray) -> list[Partition]:
        graph = nx.from_numpy_array((a > 0).astype(float))
        return [Partition(nx.connected_components(graph), a.shape[0])]


class Spectral(_Proposer):
    """Spectral clustering on the precomputed affinity, for every K in ``k_range``."""

    name = "spectral"

    def __init__(
        self, k_range: Sequence[int] | None = None, seed: int = 0, max_block_size: int | None = None
    ):
        super().__init__(max_block_size)
        self.k_range, self.seed = k_range, seed

    def _propose(self, a: np.ndarray) -> list[Partition]:
        n = a.shape[0]
        ks = [k for k in (self.k_range or range(2, min(n, 12) + 1)) if 2 <= k < n]
        if not ks:  # too few agents to split
            return [Partition.single(n)]
        if not a.any():  # no structure to cut: any k blocks would be arbitrary, so the trivial ones
            return [Partition.single(n), Partition.singletons(n)]
        found = []
        # a tiny ridge keeps the affinity connected, so scikit-learn's embedding is defined
        ridged = a + 1e-9 * (1 - np.eye(n))
        for k in ks:
            labels = SpectralClustering(
                k, affinity="precomputed", random_state=self.seed, assign_labels="cluster_qr"
            ).fit_predict(ridged)
            found.append(partition_from_labels(labels))
        return found


class Modularity(_Proposer):
    """Louvain and greedy modularity communities over a sweep of resolutions."""

    name = "modularity"

    def __init__(
        self,
        resolutions: Sequence[float] = (0.5, 1.0, 1.5, 2.0),
        seed: int = 0,
        max_block_size: int | None = None,
    ) -> None:
        super().__init__(max_block_size)
        self.resolutions, self.seed = tuple(resolutions), seed

    def _propose(self, a: np.ndarray) -> list[Partition]:
        n = a.shape[0]
        graph = nx.from_numpy_array(a)
        if graph.number_of_edges() == 0:
            return [Partition.singletons(n)]
        found = []
        for r in self.resolutions:
            found.append(Partition(nx.community.louvain_communities(graph, resolution=r, seed=self.seed), n))
            found.append(Partition(nx.community.greedy_modularity_communities(graph, resolution=r), n))
        return found


class Agglomerative(_Proposer):
    """Average-linkage clustering on the distance ``max(a) - a``, cut at every level."""

    name = "agglomerative"

    def _propose(self, a: np.ndarray) -> list[Partition]:
        n = a.shape[0]
        if n < 3:
            return [Partition.single(n), Partition.singletons(n)]
        distance = a.max() - a
        np.fill_diagonal(distance, 0.0)
        tree = linkage(squareform(distance, checks=False), method="average")
        return [partition_from_labels(fcluster(tree, k, criterion="maxclust")) for k in range(1, n + 1)]


PROPOSERS = {p.name: p for p in (Components, Spectral, Modularity, Agglomerative, Singletons, SingleBlock)}


def partition_from_labels(labels: Sequence[int]) -> Partition:
    blocks: dict[int, list[int]] = {}
    for agent, label in enumerate(labels):
        blocks.setdefault(int(label), []).append(agent)
    return Partition(blocks.values(), len(labels))


def split_large(partition: Partition, a: np.ndarray, max_size: int | None) -> Partition:
    """Split every block larger than ``max_size`` into two halves ordered by its Fiedler
    vector (the weakest cut of the block's own affinity), recursively."""
    if max_size is None:
        return partition
    if max_size < 1:
        raise PartitionError(f"max_block_size must be at least 1, got {max_size}")
    blocks: list[tuple[int, ...]] = []
    pending = list(partition.blocks)
    while pending:
        block = pending.pop()
        if len(block) <= max_size:
            blocks.append(block)
            continue
        sub = a[np.ix_(block, block)]
        laplacian = np.diag(sub.sum(1)) - sub
        fiedler = np.linalg.eigh(laplacian)[1][:, 1]
        order = np.argsort(fiedler, kind="stable")
        half = len(block) // 2
        pending += [tuple(block[i] for i in order[:half]), tuple(block[i] for i in order[half:])]
    return Partition(blocks, partition.n_agents)
