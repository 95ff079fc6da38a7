"""The study grid: every (env, algorithm, partition, kappa, setting, seed) cell and its train config.

Each cell is one ``locfac train`` run in its own directory
``<env>/<alg>/<partition>/kappa<k>/[<setting>/]seed<s>`` (the setting only when it is not
the default one).  Its partition and dependency graph are
written inline in its config (JSON), so a cell runs the same wherever it runs.
Baselines whose algorithm fixes the partition (facmac, qmix: one block; iql:
singletons) get one cell per seed, not one per partition and kappa.  Partitions found
under several names (the top candidate is often the env's ``groups``) are one partition
labelled with every name, ``top0=groups``.  A cell that would train exactly what an
earlier cell of the same seed trains (Loc-PPO over singletons with no edge between them is
IPPO; Loc-FACMAC over one block is FACMAC) is not trained again: its ``same_as`` names
that cell, whose results it shares.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from typing import Any

import networkx as nx

from locfacmac.algorithms import ALGORITHMS
from locfacmac.envs.base import VecEnv
from locfacmac.partition_spec import resolve_graph, resolve_partition
from locfacmac.train_config import TrainConfig, resolve_train_config
from partitioning import Partition
from partitioning.spec import GraphSpec, PartitionSpec
from studies.study_config import DEFAULT_SETTING, EnvEntry, StudyConfig


@dataclass(frozen=True)
class Cell:
    env: str  # the env entry's key
    alg: str
    partition: str  # label
    kappa: int
    seed: int
    blocks: tuple[tuple[int, ...], ...]
    mixer_cost: int  # sum over blocks of |N_kappa(J)|
    largest_neighbourhood: int
    config: TrainConfig
    setting: str = DEFAULT_SETTING  # the study's named train overrides this cell ran with
    same_as: str | None = None  # the path of an earlier cell that trains the same run

    @property
    def trained_path(self) -> str:
        """The folder holding this cell's run: its own, or that of the cell it repeats."""
        return self.same_as or self.path

    @property
    def path(self) -> str:
        setting = "" if self.setting == DEFAULT_SETTING else f"{self.setting}/"
        return f"{self.env}/{self.alg}/{self.partition}/kappa{self.kappa}/{setting}seed{self.seed}"

    @property
    def variant(self) -> str:
        """The name of what is compared across seeds: ``locfacmac[top0=groups]``, ``facmac``,
        ``qmix +paper`` (a setting other than the default)."""
        name = self.alg
        if ALGORITHMS[self.alg].partition is None:
            name += f"[{self.partition}" + (f", kappa {self.kappa}]" if self.kappa != 1 else "]")
        return name if self.setting == DEFAULT_SETTING else f"{name} +{self.setting}"


def labelled_partitions(named: list[tuple[str, Partition]]) -> list[tuple[str, Partition]]:
    """One entry per distinct partition, its label every name it was found under."""
    merged: dict[Partition, list[str]] = {}
    for name, partition in named:
        merged.setdefault(partition, []).append(name)
    return [("=".join(names), partition) for partition, names in merged.items()]


def training_identity(config: TrainConfig, blocks: tuple[tuple[int, ...], ...], hoods: list) -> str:
    """What decides a run: the learner and mixer its algorithm picks, the blocks and their
    neighbourhoods (which the partition, graph and kappa only lead to), and every other field."""
    spec = ALGORITHMS[config.alg]
    plain = {k: v for k, v in config.to_dict().items() if k not in ("alg", "partition", "graph", "kappa")}
    hoods = [sorted(h) for h in hoods]
    return json.dumps([spec.learner, spec.mixer, blocks, hoods, plain], sort_keys=True, default=str)


def env_cells(
    study: StudyConfig, entry: EnvEntry, env: VecEnv, candidates: list[Partition], graph: nx.Graph | None
) -> list[Cell]:
    """The cells of one env; ``candidates`` are the discovered partitions best first, and
    ``graph`` the graph kappa hops are counted on (None: the env's true graph)."""
    named = [(f"top{r}", p) for r, p in enumerate(candidates[: study.partitions.top])]
    named += [(label, resolve_partition(spec, env)) for label, spec in study.partitions.references]
    choices = labelled_partitions(named)
    graph_spec = GraphSpec.of(graph) if graph is not None else GraphSpec()
    cells: list[Cell] = []
    trained: dict[str, str] = {}  # each run's identity: the first cell that trains it
    for alg in study.algorithms:
        spec = ALGORITHMS[alg]
        if spec.partition is not None:
            options = [(spec.partition, resolve_partition(PartitionSpec.named(spec.partition), env))]
            kappas = [spec.kappa if spec.kappa is not None else study.kappas[0]]
        else:
            options, kappas = choices, list(study.kappas)
        for label, partition in options:
            for kappa in kappas:
                hop_graph = graph if graph is not None else resolve_graph(GraphSpec(), env, kappa, partition)
                hoods = partition.neighbourhoods(hop_graph, kappa)
                for (setting, chosen), seed in (
                    (s, seed) for s in study.settings.items() for seed in study.seeds
                ):
                    overrides: dict[str, Any] = {
                        **study.train,
                        **entry.train,
                        **chosen,
                        "env": entry.name,
                        "env_args": dict(entry.args),
                        "alg": alg,
                        "partition": spec.partition or PartitionSpec.of(partition),
                        "graph": graph_spec,
                        "kappa": kappa,
                        "seed": seed,
                        "steps": entry.steps or study.steps,
                    }
                    config = resolve_train_config(overrides)
                    cell = Cell(
                        entry.key,
                        alg,
                        label,
                        kappa,
                        seed,
                        partition.blocks,
                        sum(len(h) for h in hoods),
                        max(len(h) for h in hoods),
                        config,
                        setting,
                    )
                    first = trained.setdefault(training_identity(config, partition.blocks, hoods), cell.path)
                    cells.append(cell if first == cell.path else replace(cell, same_as=first))
    return cells
