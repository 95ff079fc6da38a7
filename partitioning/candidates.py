"""Scoring and ranking candidate partitions, merging the same partition found by several proposers.

Scores of a partition P of an affinity A (symmetric, zero diagonal):

- ``modularity``: Newman's weighted modularity of P on the graph of A;
- ``inside_share``: the share of the affinity mass sum_ij A_ij that falls inside blocks;
- ``normalised_cut``: sum over blocks of cut(J, rest) / vol(J) (0 for a block of volume 0);
- ``silhouette``: the mean silhouette of the agents under the distance max(A) - A
  (0 for one block or all singletons, where it is undefined);
- ``n_blocks``; ``mixer_cost``: sum over blocks of |N_kappa(J)| (the mixers' total inputs)
  and ``largest_neighbourhood``: max |N_kappa(J)|, with hops on the dependency graph
  (by default the graph of A > 0).

Ranking (best first): highest silhouette, then lowest mixer cost, then more blocks.
Silhouette, not modularity, leads because modularity's resolution limit merges small
blocks into large ones: on planted blocks of unequal sizes with noise, ranking by
modularity put the planted partition first in 18 of 27 cases, by silhouette in 26.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import networkx as nx
import numpy as np
from sklearn.metrics import silhouette_score

from partitioning.errors import PartitionError
from partitioning.partition import Partition, check_kappa
from partitioning.proposers import PROPOSERS, Modularity, Spectral, affinity_of


@dataclass(frozen=True)
class Candidate:
    partition: Partition
    scores: dict[str, float]
    methods: tuple[str, ...]
    neighbourhoods: tuple[tuple[int, ...], ...]

    def to_dict(self) -> dict:
        return {
            "blocks": [list(b) for b in self.partition.blocks],
            "scores": self.scores,
            "methods": list(self.methods),
            "neighbourhoods": [list(h) for h in self.neighbourhoods],
        }


def score(
    partition: Partition, a: np.ndarray, kappa: int, hop_graph: nx.Graph | None = None
) -> tuple[dict[str, float], tuple[tuple[int, ...], ...]]:
    total = a.sum()  # 2m: every edge counted from both ends
    member = np.zeros((a.shape[0], len(partition)))
    for k, block in enumerate(partition.blocks):
        member[list(block), k] = 1.0
    within = np.einsum("ik,ij,jk->k", member, a, member)  # [K] affinity inside each block
    volume = member.T @ a.sum(1)  # [K]
    cut = volume - within
    ncut = float(np.sum(np.divide(cut, volume, out=np.zeros_like(cut), where=volume > 0)))
    # Newman's modularity from the same sums: sum_k within_k / 2m - (vol_k / 2m)^2
    modularity = float(np.sum(within / total - (volume / total) ** 2)) if total > 0 else 0.0
    hops = hop_graph if hop_graph is not None else nx.from_numpy_array((a > 0).astype(float))
    hoods = partition.neighbourhoods(hops, kappa)
    scores = {
        "silhouette": silhouette(partition, a),
        "modularity": float(modularity),
        "inside_share": float(within.sum() / total) if total > 0 else 0.0,
        "normalised_cut": ncut,
        "n_blocks": len(partition),
        "mixer_cost": sum(len(h) for h in hoods),
        "largest_neighbourhood": max(len(h) for h in hoods),
    }
    return scores, hoods


def silhouette(partition: Partition, a: np.ndarray) -> float:
    n, k = partition.n_agents, len(partition)
    if not 1 < k < n:
        return 0.0
    distance = a.max() - a
    np.fill_diagonal(distance, 0.0)
    if not distance.any():
        return 0.0
    labels = np.zeros(n, dtype=int)
    for index, block in enumerate(partition.blocks):
        labels[list(block)] = index
    return float(silhouette_score(distance, labels, metric="precomputed"))


def rank_key(candidate: Candidate) -> tuple:
    s = candidate.scores
    return (-round(s["silhouette"], 12), s["mixer_cost"], -s["n_blocks"], candidate.partition.blocks)


def propose(
    affinity: nx.Graph | np.ndarray,
    *,
    methods: Sequence[str] | None = None,
    kappa: int = 1,
    k_range: Sequence[int] | None = None,
    max_block_size: int | None = None,
    seed: int = 0,
    hop_graph: nx.Graph | None = None,
) -> list[Candidate]:
    """Every proposer's partitions of ``affinity``, scored, merged and ranked best first.

    ``hop_graph`` is the graph kappa hops are counted on (default: affinity > 0; pass the
    thresholded dependency graph when the affinity is a dense xi)."""
    check_kappa(kappa)
    a = affinity_of(affinity)
    found: dict[Partition, list[str]] = {}
    for name in methods or list(PROPOSERS):
        proposer = make_proposer(name, k_range, max_block_size, seed)
        for partition in proposer.fit(a):
            found.setdefault(partition, [])
            if name not in found[partition]:
                found[partition].append(name)
    candidates = []
    for partition, names in found.items():
        scores, hoods = score(partition, a, kappa, hop_graph)
        candidates.append(Candidate(partition, scores, tuple(names), hoods))
    return sorted(candidates, key=rank_key)


def make_proposer(name: str, k_range: Sequence[int] | None, max_block_size: int | None, seed: int):
    """The proposer registered as ``name``, configured; an unknown name lists the valid ones."""
    if name not in PROPOSERS:
        raise PartitionError(f"unknown partition method {name!r}; valid methods are {', '.join(PROPOSERS)}")
    cls = PROPOSERS[name]
    if cls is Spectral:
        return cls(k_range=k_range, seed=seed, max_block_size=max_block_size)
    if cls is Modularity:
        return cls(seed=seed, max_block_size=max_block_size)
    return cls(max_block_size=max_block_size)
