"""A run's partition and graph specs resolved against an environment's agents.

The specs themselves (what a user may write, how it is parsed and written back) are
``partitioning.spec``; this adds only what an environment knows: its agents, its
reward groups and its true graph.
"""

from __future__ import annotations

import networkx as nx

from locfacmac.envs.base import VecEnv
from partitioning import Partition
from partitioning.spec import GraphSpec, PartitionSpec


def resolve_partition(spec: PartitionSpec, env: VecEnv) -> Partition:
    """The partition ``spec`` names, over ``env``'s agents."""
    return spec.resolve(env.n_agents, env.reward_groups, env.true_graph, env.name)


def resolve_graph(spec: GraphSpec, env: VecEnv) -> nx.Graph:
    """The dependency graph ``spec`` names (its nodes must be ``env``'s agents)."""
    return spec.resolve(env.n_agents, env.true_graph)
