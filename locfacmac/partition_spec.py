"""A run's partition and graph specs resolved against an environment's agents.

The specs themselves (what a user may write, how it is parsed and written back) are
``partitioning.spec``; this adds only what an environment knows: its agents, its
reward groups and its true graph, where it has one.
"""

from __future__ import annotations

from collections.abc import Callable

import networkx as nx

from locfacmac.envs.base import VecEnv
from partitioning import Partition, PartitionError
from partitioning.spec import GraphSpec, PartitionSpec


def known_graph(env: VecEnv) -> Callable[[], nx.Graph]:
    """``env.true_graph`` where the env knows its graph; otherwise a call that says how to
    name one (an env nobody wrote here has no true graph: discovery finds one)."""

    def graph() -> nx.Graph:
        found = env.true_graph()
        if found is None:
            raise PartitionError(
                f"{env.name} has no known dependency graph; discover one (locfac discover --env "
                f"{env.name} --out DIR) and name DIR/graph.json as the graph"
            )
        return found

    return graph


def resolve_partition(spec: PartitionSpec, env: VecEnv) -> Partition:
    """The partition ``spec`` names, over ``env``'s agents."""
    return spec.resolve(env.n_agents, env.reward_groups, known_graph(env), env.name)


def resolve_graph(
    spec: GraphSpec, env: VecEnv, kappa: int | None = None, partition: Partition | None = None
) -> nx.Graph:
    """The dependency graph ``spec`` names (its nodes must be ``env``'s agents).  With
    ``kappa`` 0, or one block of every agent (FACMAC's), the neighbourhoods need no edges,
    so an env without a known graph needs none named."""
    no_edges_needed = kappa == 0 or (partition is not None and len(partition.blocks) == 1)
    if no_edges_needed and spec == GraphSpec() and env.true_graph() is None:
        graph = nx.Graph()
        graph.add_nodes_from(range(env.n_agents))
        return graph
    return spec.resolve(env.n_agents, known_graph(env))


def labelled_partitions(named: list[tuple[str, Partition]]) -> list[tuple[str, Partition]]:
    """One entry per distinct partition, its label every name it was found under."""
    merged: dict[Partition, list[str]] = {}
    for name, partition in named:
        merged.setdefault(partition, []).append(name)
    return [("=".join(names), partition) for partition, names in merged.items()]
