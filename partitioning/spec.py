"""What a run trains over, as typed values parsed once where the user wrote them.

A :class:`PartitionSpec` names a partition before the agents are known: one of
``single``, ``singletons``, ``groups`` (the environment's reward groups), ``true`` (the
connected components of its true graph), given blocks, a JSON file holding a
partition, or ``partitions.json#N`` (candidate N, 0 = best, of a ``locfac partition``
output).  A :class:`GraphSpec` names the dependency graph kappa hops are counted on:
the environment's true graph, a graph file, or given edges.

Both are parsed from what a user or a config file wrote (:meth:`PartitionSpec.parse`,
:meth:`GraphSpec.parse`), resolved against an environment's agents when a run is
built (``resolve``), and written back as plain values (``to_plain``) for
``config.yaml`` and checkpoints; given blocks are written by :meth:`Partition.to_json`.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import networkx as nx

from partitioning.errors import PartitionError
from partitioning.graph_io import read_graph
from partitioning.partition import Partition
from partitioning.partitions_file import read_partitions

NAMED_SPECS = ("single", "singletons", "groups", "true")


@dataclass(frozen=True)
class PartitionSpec:
    """Exactly one of ``name`` (in :data:`NAMED_SPECS`), ``blocks`` or ``file`` (with
    ``index`` for a candidate of a ``partitions.json``)."""

    name: str | None = None
    blocks: Partition | None = None
    file: str | None = None
    index: int | None = None

    @classmethod
    def named(cls, name: str) -> PartitionSpec:
        if name not in NAMED_SPECS:
            raise PartitionError(f"partition {name!r}: expected one of {', '.join(NAMED_SPECS)}")
        return cls(name=name)

    @classmethod
    def of(cls, partition: Partition) -> PartitionSpec:
        return cls(blocks=partition)

    @classmethod
    def parse(cls, value: Any) -> PartitionSpec:
        """A spec from a SPEC string, a JSON text of blocks (``Partition.to_json`` or a bare
        list of lists), a list of blocks, a ``{"n_agents", "blocks"}`` mapping or a spec."""
        if isinstance(value, PartitionSpec):
            return value
        if isinstance(value, bool):  # ``--set partition=true`` arrives as JSON true
            value = str(value).lower()
        if isinstance(value, Partition):
            return cls.of(value)
        if isinstance(value, (list, tuple)):
            return cls.of(Partition(value))
        if isinstance(value, dict):
            return cls.of(Partition.from_json(json.dumps(value)))
        if not isinstance(value, str) or not value.strip():
            raise PartitionError(f"partition must be a SPEC string or a list of blocks, got {value!r}")
        text = value.strip()
        if text in NAMED_SPECS:
            return cls(name=text)
        if text[0] in "[{":
            return cls.of(Partition.from_json(text))
        name, _, index_text = text.partition("#")
        if Path(name).suffix.lower() != ".json":
            raise PartitionError(
                f"partition {text!r}: expected one of {', '.join(NAMED_SPECS)}, a .json file or file.json#N"
            )
        if not index_text:
            return cls(file=name)
        try:
            index = int(index_text)
        except ValueError:
            raise PartitionError(
                f"partition {text!r}: #N must be a candidate number, got {index_text!r}"
            ) from None
        return cls(file=name, index=index)

    def resolve(
        self,
        n_agents: int,
        reward_groups: Sequence[Sequence[int]] | None,
        true_graph: Callable[[], nx.Graph],
        owner: str = "the env",
    ) -> Partition:
        """The partition over agents ``0..n_agents-1``; ``owner`` names the env in errors."""
        if self.blocks is not None:
            if self.blocks.n_agents != n_agents:
                return Partition(self.blocks.blocks, n_agents)  # says which agents are wrong
            return self.blocks
        if self.name == "single":
            return Partition.single(n_agents)
        if self.name == "singletons":
            return Partition.singletons(n_agents)
        if self.name == "groups":
            if reward_groups is None:
                raise PartitionError(
                    f"partition 'groups': {owner} has no reward groups; use one of "
                    f"single, singletons, true or a JSON file"
                )
            return Partition(reward_groups, n_agents)
        if self.name == "true":
            return Partition.from_graph_components(true_graph())
        return self._from_file(n_agents)

    def _from_file(self, n_agents: int) -> Partition:
        path = Path(self.file)
        if not path.is_file():
            raise PartitionError(f"partition {self}: no such file {self.file}")
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as error:
            raise PartitionError(f"partition {self}: malformed JSON ({error.msg})") from None
        except OSError as error:
            raise PartitionError(f"partition {self}: cannot read {self.file} ({error.strerror})") from None
        if isinstance(data, dict) and "candidates" in data:
            candidates = read_partitions(path)
            index = self.index or 0
            if not 0 <= index < len(candidates):
                raise PartitionError(
                    f"partition {self}: {self.file} holds candidates 0..{len(candidates) - 1}"
                )
            data = {"n_agents": candidates[index].n_agents, "blocks": candidates[index].blocks}
        elif self.index is not None:
            raise PartitionError(f"partition {self}: #N needs a partitions.json with a 'candidates' list")
        blocks = data["blocks"] if isinstance(data, dict) and "blocks" in data else data
        if isinstance(data, dict) and data.get("n_agents", n_agents) != n_agents:
            raise PartitionError(
                f"partition {self} is over {data['n_agents']} agents; the env has {n_agents}"
            )
        try:
            return Partition(blocks, n_agents)
        except PartitionError as error:
            raise PartitionError(f"partition {self}: {error}") from None

    def to_plain(self) -> str:
        """The text ``parse`` reads back: the SPEC, or the blocks as ``Partition.to_json``."""
        if self.blocks is not None:
            return self.blocks.to_json()
        return str(self)

    def __str__(self) -> str:
        if self.name is not None:
            return self.name
        if self.blocks is not None:
            return str([list(b) for b in self.blocks.blocks])
        return f"{self.file}#{self.index}" if self.index is not None else str(self.file)


@dataclass(frozen=True)
class GraphSpec:
    """The dependency graph: the env's true graph (neither field), a file, or given edges."""

    file: str | None = None
    edges: tuple[tuple[int, int], ...] | None = None

    @classmethod
    def of(cls, graph: nx.Graph) -> GraphSpec:
        return cls(edges=tuple(sorted((int(min(u, v)), int(max(u, v))) for u, v in graph.edges)))

    @classmethod
    def parse(cls, value: Any) -> GraphSpec:
        """``None`` (the true graph), a file path, a JSON text of edges or a list of edges."""
        if isinstance(value, GraphSpec):
            return value
        if value is None:
            return cls()
        if isinstance(value, str) and value.lstrip().startswith("["):
            try:
                value = json.loads(value)
            except json.JSONDecodeError as error:
                raise PartitionError(f"graph {value!r}: malformed inline JSON ({error.msg})") from None
        if isinstance(value, (list, tuple)):
            edges = []
            for edge in value:
                if (
                    not isinstance(edge, (list, tuple))
                    or len(edge) not in (2, 3)
                    or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in edge[:2])
                ):
                    raise PartitionError(
                        f"graph edge {edge!r}: expected [i, j] or [i, j, weight] of agent indices"
                    )
                edges.append((int(edge[0]), int(edge[1])))
            return cls(edges=tuple(edges))
        if isinstance(value, str) and value.strip():
            return cls(file=value)
        raise PartitionError(f"graph must be a file path or a list of edges, got {value!r}")

    def resolve(self, n_agents: int, true_graph: Callable[[], nx.Graph]) -> nx.Graph:
        """The graph over agents ``0..n_agents-1``."""
        if self.file is not None:
            return read_graph(self.file, n_agents)
        if self.edges is None:
            return true_graph()
        graph = nx.Graph()
        graph.add_nodes_from(range(n_agents))
        for u, v in self.edges:
            if not (u < n_agents and v < n_agents):
                raise PartitionError(f"graph edge {[u, v]}: expected agents 0..{n_agents - 1}")
            graph.add_edge(u, v)
        return graph

    def to_plain(self) -> str | list[list[int]] | None:
        if self.edges is not None:
            return [list(e) for e in self.edges]
        return self.file
