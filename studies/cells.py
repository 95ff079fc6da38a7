"""The study grid: every (env, algorithm, partition, kappa, setting, seed) cell and its train config.

Each cell is one ``locfac train`` run in its own directory
``<env>/<alg>/<partition>/kappa<k>/[<setting>/]seed<s>`` (the setting only when it is not
the default one).  Its partition and dependency graph are
written inline in its config (JSON), so a cell runs the same wherever it runs.
Baselines whose algorithm fixes the partition (facmac, qmix: one block; iql:
singletons) get one cell per seed, not one per partition and kappa.  Partitions found
under several names (the top candidate is often the env's ``groups``) are one partition
labelled with every name, ``top0=groups``.
"""

from __future__ import annotations

from dataclasses import dataclass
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


def env_cells(
    study: StudyConfig, entry: EnvEntry, env: VecEnv, candidates: list[Partition], graph: nx.Graph | None
) -> list[Cell]:
    """The cells of one env; ``candidates`` are the discovered partitions best first, and
    ``graph`` the graph kappa hops are counted on (None: the env's true graph)."""
    named = [(f"top{r}", p) for r, p in enumerate(candidates[: study.partitions.top])]
    named += [(label, resolve_partition(spec, env)) for label, spec in study.partitions.references]
    choices = labelled_partitions(named)
    graph_spec = GraphSpec.of(graph) if graph is not None else GraphSpec()
    cells = []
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
                    cells.append(
                        Cell(
                            entry.key,
                            alg,
                            label,
                            kappa,
                            seed,
                            partition.blocks,
                            sum(len(h) for h in hoods),
                            max(len(h) for h in hoods),
                            resolve_train_config(overrides),
                            setting,
                        )
                    )
    return cells
