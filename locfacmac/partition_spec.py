"""Turning a partition SPEC and a graph file into the partition and graph a learner uses.

A SPEC (DESIGN.md, user-facing contract) is one of ``single``, ``singletons``,
``groups`` (the environment's reward groups), ``true`` (the connected components of its
``true_graph()``), a JSON file holding a partition, or ``partitions.json#N``: candidate
N (0 = best) of a ``locfac partition`` output.  The blocks may also be written inline
as JSON (``[[0, 1], [2, 3]]``), and the graph as an inline JSON edge list
(``[[0, 1], [1, 2]]``): a study's cells use that so that each run's ``config.yaml`` is
self-contained wherever it runs.
"""

from __future__ import annotations

import json
from pathlib import Path

import networkx as nx

from locfacmac.envs.base import VecEnv
from partitioning import Partition, PartitionError
from partitioning.graph_io import read_graph

NAMED_SPECS = ("single", "singletons", "groups", "true")


def resolve_partition(spec: str, env: VecEnv) -> Partition:
    """The partition ``spec`` names, over ``env``'s agents."""
    n = env.n_agents
    if spec == "single":
        return Partition.single(n)
    if spec == "singletons":
        return Partition.singletons(n)
    if spec == "groups":
        if not hasattr(env, "reward_groups"):
            raise PartitionError(f"partition 'groups': {env.name} has no reward groups; use one of "
                                 f"single, singletons, true or a JSON file")  # fmt: skip
        return Partition(env.reward_groups, n)
    if spec == "true":
        return Partition.from_graph_components(env.true_graph())
    if spec.lstrip().startswith("["):
        return Partition(_inline_json(spec, "partition"), n)
    return _partition_from_file(spec, n)


def _inline_json(text: str, what: str) -> list:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise PartitionError(f"{what} {text!r}: malformed inline JSON ({error.msg})") from None
    if not isinstance(value, list) or not all(isinstance(x, list) for x in value):
        raise PartitionError(f"{what} {text!r}: inline JSON must be a list of lists")
    return value


def _partition_from_file(spec: str, n_agents: int) -> Partition:
    name, _, index_text = spec.partition("#")
    path = Path(name)
    if not path.suffix.lower() == ".json":
        raise PartitionError(
            f"partition {spec!r}: expected one of {', '.join(NAMED_SPECS)}, a .json file or file.json#N"
        )
    if not path.is_file():
        raise PartitionError(f"partition {spec!r}: no such file {name}")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise PartitionError(f"partition {spec!r}: malformed JSON ({error.msg})") from None
    if isinstance(data, dict) and "candidates" in data:
        candidates = data["candidates"]
        try:
            index = int(index_text or 0)
        except ValueError:
            raise PartitionError(
                f"partition {spec!r}: #N must be a candidate number, got {index_text!r}"
            ) from None
        if not 0 <= index < len(candidates):
            raise PartitionError(f"partition {spec!r}: {name} holds candidates 0..{len(candidates) - 1}")
        data = candidates[index]
    elif index_text:
        raise PartitionError(f"partition {spec!r}: #N needs a partitions.json with a 'candidates' list")
    blocks = data["blocks"] if isinstance(data, dict) and "blocks" in data else data
    if isinstance(data, dict) and "n_agents" in data and data["n_agents"] != n_agents:
        raise PartitionError(f"partition {spec!r} is over {data['n_agents']} agents; the env has {n_agents}")
    try:
        return Partition(blocks, n_agents)
    except PartitionError as error:
        raise PartitionError(f"partition {spec!r}: {error}") from None


def resolve_graph(path: str | None, env: VecEnv) -> nx.Graph:
    """The dependency graph in ``path`` (its nodes must be ``env``'s agents), else ``env.true_graph()``."""
    if path is None:
        return env.true_graph()
    if path.lstrip().startswith("["):
        return inline_graph(_inline_json(path, "graph"), env.n_agents)
    return read_graph(path, env.n_agents)


def inline_graph(edges: list, n_agents: int) -> nx.Graph:
    """The graph over agents 0..n_agents-1 with ``edges`` (pairs, or triples ending in a weight)."""
    graph = nx.Graph()
    graph.add_nodes_from(range(n_agents))
    for edge in edges:
        if len(edge) not in (2, 3) or not all(isinstance(v, int) and 0 <= v < n_agents for v in edge[:2]):
            raise PartitionError(f"graph edge {edge!r}: expected [i, j] or [i, j, weight] with agents "
                                 f"0..{n_agents - 1}")  # fmt: skip
        graph.add_edge(edge[0], edge[1], **({"weight": float(edge[2])} if len(edge) == 3 else {}))
    return graph
