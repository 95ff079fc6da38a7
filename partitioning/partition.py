"""The one ``Partition`` type of the toolkit and the kappa-hop neighbourhoods of its blocks.

A partition P = {J_1 .. J_K} of agents 0..N-1 is a set of disjoint, non-empty blocks
covering every agent (paper Section II).  Loc-FACMAC gives each block J a mixer fed by
the critics of N_kappa(J): the agents within ``kappa`` hops of J in the dependency graph
(paper Section IV-A, Algorithm 1).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import networkx as nx

from groundwork.cover import cover_problems
from partitioning.errors import PartitionError


@dataclass(frozen=True, init=False)
class Partition:
    """Disjoint blocks covering agents ``0..n_agents-1``, validated on construction.

    Blocks are stored as sorted tuples, ordered by their smallest agent, so two
    partitions with the same blocks compare equal however they were written.

    >>> Partition([[3, 2], [0, 1]], n_agents=4).blocks
    ((0, 1), (2, 3))
    """

    blocks: tuple[tuple[int, ...], ...]
    n_agents: int

    def __init__(self, blocks: Iterable[Iterable[int]], n_agents: int | None = None) -> None:
        try:
            listed = [list(block) for block in blocks]
        except TypeError:
            raise PartitionError(f"a partition is a list of lists of agent indices, got {blocks!r}") from None
        members = [a for block in listed for a in block]
        if any(isinstance(a, bool) or not isinstance(a, int) for a in members):
            raise PartitionError(f"partition blocks must hold integer agent indices, got {listed!r}")
        if not listed:
            raise PartitionError("a partition needs at least one block")
        if any(not block for block in listed):
            raise PartitionError("a partition block is empty")
        n = n_agents if n_agents is not None else max(members) + 1
        if isinstance(n, bool) or not isinstance(n, int) or n <= 0:
            raise PartitionError(f"n_agents must be a positive integer, got {n_agents!r}")
        repeated, unknown, missing = cover_problems(listed, n)
        if repeated:
            raise PartitionError(f"partition blocks overlap: agents {repeated} are in more than one block")
        if unknown:
            raise PartitionError(
                f"partition names agents {unknown} that do not exist (agents are 0..{n - 1})"
            )
        if missing:
            raise PartitionError(f"partition misses agents {missing}")
        ordered = tuple(sorted(tuple(sorted(block)) for block in listed))
        object.__setattr__(self, "blocks", ordered)
        object.__setattr__(self, "n_agents", n)

    @classmethod
    def single(cls, n_agents: int) -> Partition:
        """One block of every agent (QMIX, FACMAC)."""
        return cls([range(n_agents)], n_agents)

    @classmethod
    def singletons(cls, n_agents: int) -> Partition:
        """One block per agent (IQL, VDN, and the paper's multi-cart-pole and BCN setting)."""
        return cls([[i] for i in range(n_agents)], n_agents)

    @classmethod
    def from_graph_components(cls, graph: nx.Graph) -> Partition:
        """The connected components of ``graph`` (whose nodes must be 0..N-1)."""
        check_graph_nodes(graph, graph.number_of_nodes())
        return cls(nx.connected_components(graph), graph.number_of_nodes())

    def __len__(self) -> int:
        return len(self.blocks)

    def block_of(self) -> tuple[int, ...]:
        """For each agent, the index of its block."""
        owner = [0] * self.n_agents
        for k, block in enumerate(self.blocks):
            for a in block:
                owner[a] = k
        return tuple(owner)

    def neighbourhoods(self, graph: nx.Graph, kappa: int) -> tuple[tuple[int, ...], ...]:
        """N_kappa(J) for every block J, in block order (see :func:`kappa_hop_neighbourhood`)."""
        check_graph_nodes(graph, self.n_agents)
        return tuple(kappa_hop_neighbourhood(graph, block, kappa) for block in self.blocks)

    def to_json(self) -> str:
        return json.dumps({"n_agents": self.n_agents, "blocks": [list(b) for b in self.blocks]})

    @classmethod
    def from_json(cls, text: str) -> Partition:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise PartitionError(f"partition JSON is malformed ({error.msg})") from None
        if isinstance(data, list):
            return cls(data)
        if not isinstance(data, dict) or "blocks" not in data:
            raise PartitionError(
                'a partition JSON is {"n_agents": N, "blocks": [[...], ...]} or a list of blocks'
            )
        return cls(data["blocks"], data.get("n_agents"))


def check_kappa(kappa: int) -> int:
    if isinstance(kappa, bool) or not isinstance(kappa, int) or kappa < 0:
        raise PartitionError(f"kappa must be a non-negative integer, got {kappa!r}")
    return kappa


def check_graph_nodes(graph: nx.Graph, n_agents: int) -> None:
    """The graph's nodes must be exactly the agents ``0..n_agents-1``."""
    nodes = set(graph.nodes)
    expected = set(range(n_agents))
    if nodes != expected:
        unknown = sorted(nodes - expected, key=str)
        missing = sorted(expected - nodes)
        detail = []
        if unknown:
            detail.append(f"unknown nodes {unknown}")
        if missing:
            detail.append(f"missing agents {missing}")
        raise PartitionError(f"graph nodes must be the agents 0..{n_agents - 1}: {', '.join(detail)}")


def kappa_hop_neighbourhood(graph: nx.Graph, block: Sequence[int], kappa: int) -> tuple[int, ...]:
    """Agents within ``kappa`` hops of any agent of ``block`` (the block included), sorted.

    Hops count edges, whatever weights the edges carry.
    """
    check_kappa(kappa)
    reached = set(block)
    frontier = set(block)
    for _ in range(kappa):
        frontier = {n for a in frontier for n in graph[a]} - reached
        if not frontier:
            break
        reached |= frontier
    return tuple(sorted(reached))
