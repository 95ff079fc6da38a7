"""The typed study config: what to discover, which partitions, which algorithms, seeds and budgets.

A study is a grid of cells, one ``locfac train`` run each: (env, algorithm, partition,
kappa, seed).  Every field has a default; YAML (``--config`` or a preset in
``studies/presets/``) only overrides them.  Sections:

``envs``        a list of ``{name, args, steps, train, label}`` (``args`` are env overrides,
                ``steps`` and ``train`` override the study's for that env)
``discovery``   ``locfac discover`` settings (``set`` takes any DiscoverConfig field)
``partitions``  the ``top`` N candidates of ``locfac partition`` plus ``fixed`` references
``algorithms``  any of the registry's names; baselines with a fixed partition get one cell
``kappas``, ``seeds``, ``steps``, ``train`` (TrainConfig overrides for every cell)
``settings``    named sets of TrainConfig overrides, one more dimension of the grid
``evaluation``  greedy episodes for each cell's final return
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from depgraph.discover_config import DiscoverConfig, check_action_play, discover_config
from groundwork.configs import config_from_overrides, positive_int
from groundwork.errors import InvalidInput
from groundwork.settings import read_yaml_mapping
from locfacmac.algorithms import ALGORITHMS, algorithm
from locfacmac.envs import env_config, env_spec, make_env
from locfacmac.partition_spec import resolve_partition
from locfacmac.train_config import TrainConfig, resolve_train_config
from locfacmac.training import check_action_space
from partitioning.proposers import PROPOSERS
from partitioning.spec import NAMED_SPECS, PartitionSpec
from studies.presets import PRESETS, preset_names

# Fields a study owns per cell; setting them in ``train`` would break the grid.
CELL_FIELDS = ("env", "env_args", "alg", "partition", "graph", "kappa", "seed", "steps")
SECTIONS = (
    "discovery",
    "partitions",
    "evaluation",
    "train",
)  # the mappings ``--set SECTION.FIELD`` reaches into
GRAPHS = ("discovered", "true")
DEFAULT_SETTING = "default"  # the setting whose cells keep the plain path and variant name


@dataclass(frozen=True)
class EnvEntry:
    name: str = "hallway"
    args: dict[str, Any] = field(default_factory=dict)
    steps: int | None = None  # None: the study's steps
    train: dict[str, Any] = field(default_factory=dict)  # TrainConfig overrides for this env
    label: str | None = None  # None: the env name

    @property
    def key(self) -> str:
        # an external env's name (vmas/navigation, pkg.mod:make) becomes a folder name
        return self.label or re.sub(r"[^A-Za-z0-9_-]+", "-", self.name).strip("-")

    def validate(self) -> None:
        if not isinstance(self.name, str):
            raise InvalidInput(f"study: env names are text, got {self.name!r}")
        try:
            env_spec(self.name)
        except InvalidInput as error:
            raise InvalidInput(f"study: {error}") from None
        if not isinstance(self.args, dict):
            raise InvalidInput(f"study env {self.key}: args must be a mapping of env settings")
        env_config(self.name, **self.args)
        if self.steps is not None:
            positive_int(f"study env {self.key}", "steps", self.steps)
        check_train_overrides(self.train, f"study env {self.key}")
        if not is_label(self.key):
            raise InvalidInput(f"study env label {self.key!r}: use letters, digits, - and _ only")


@dataclass(frozen=True)
class DiscoverySettings:
    enabled: bool = True
    steps: int | None = None  # None: `locfac discover`'s default for the env
    num_envs: int | None = None
    seed: int = 0
    set: dict[str, Any] = field(default_factory=dict)  # any other DiscoverConfig field

    def validate(self) -> None:
        for key in ("steps", "num_envs"):
            if getattr(self, key) is not None:
                positive_int("study discovery", key, getattr(self, key))
        if not isinstance(self.enabled, bool):
            raise InvalidInput(f"study discovery: enabled must be true or false, got {self.enabled!r}")
        if not isinstance(self.set, dict):
            raise InvalidInput(
                f"study discovery: set must be a mapping of discover settings, got {self.set!r}"
            )

    def config_for(self, entry: EnvEntry) -> DiscoverConfig:
        """The ``locfac discover`` settings of one env of the study."""
        return discover_config(
            {
                "env": entry.name,
                "env_args": dict(entry.args),
                "steps": self.steps,
                "num_envs": self.num_envs,
                "seed": self.seed,
                **self.set,
            }
        )


@dataclass(frozen=True)
class PartitionSettings:
    top: int = 2  # candidates of `locfac partition`, best first
    # references: single, singletons, groups, true, a JSON file or partitions.json#N (any
    # `locfac train` SPEC), or {label: blocks} / {label: SPEC} to name it
    fixed: tuple[str | dict[str, list[list[int]]], ...] = ("groups",)
    methods: tuple[str, ...] | None = None  # proposers; None: all
    max_block_size: int | None = None
    graph: str = "discovered"  # kappa hops on the discovered graph, or on the env's true graph

    @cached_property
    def references(self) -> tuple[tuple[str, PartitionSpec], ...]:
        """The ``fixed`` partitions as ``(label, spec)``, parsed once."""
        found = []
        for spec in self.fixed:
            if isinstance(spec, dict):
                ((label, value),) = spec.items() if len(spec) == 1 else ((None, None),)
                if not is_label(label) or not isinstance(value, (list, str)):
                    raise InvalidInput(
                        f"study partitions: a partition of your own is {{label: [[agents], ...]}} "
                        f"or {{label: SPEC}} with a label of letters, digits, - and _; got {spec!r}"
                    )
                found.append((label, PartitionSpec.parse(value)))
            elif isinstance(spec, str) and (spec in NAMED_SPECS or ".json" in spec.lower()):
                found.append((spec_label(spec), PartitionSpec.parse(spec)))
            else:
                raise InvalidInput(
                    f"study partitions: fixed reference {spec!r} is not one of "
                    f"{', '.join(NAMED_SPECS)}, a .json file, file.json#N or {{label: blocks}}"
                )
        return tuple(found)

    def validate(self) -> None:
        if isinstance(self.top, bool) or not isinstance(self.top, int) or self.top < 0:
            raise InvalidInput(f"study partitions: top must be a count >= 0, got {self.top!r}")
        for key in ("fixed", "methods"):
            value = getattr(self, key)
            if not (isinstance(value, tuple) or (key == "methods" and value is None)):
                raise InvalidInput(f"study partitions: {key} must be a list, got {value!r}")
        _ = self.references  # parses every fixed reference now, not when the cells are planned
        unknown = [m for m in self.methods or () if m not in PROPOSERS]
        if unknown:
            raise InvalidInput(
                f"study partitions: unknown partition method {unknown[0]!r}; valid methods are {', '.join(PROPOSERS)}"
            )
        if self.max_block_size is not None:
            positive_int("study partitions", "max_block_size", self.max_block_size)
        if self.graph not in GRAPHS:
            raise InvalidInput(
                f"study partitions: graph must be one of {', '.join(GRAPHS)}, got {self.graph!r}"
            )


@dataclass(frozen=True)
class EvaluationSettings:
    episodes: int = 32
    seed: int = 12_345

    def validate(self) -> None:
        positive_int("study evaluation", "episodes", self.episodes)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise InvalidInput(f"study evaluation: seed must be an integer, got {self.seed!r}")


@dataclass(frozen=True)
class StudyConfig:
    name: str = "study"
    envs: tuple[EnvEntry, ...] = (EnvEntry(),)
    discovery: DiscoverySettings = DiscoverySettings()
    partitions: PartitionSettings = PartitionSettings()
    algorithms: tuple[str, ...] = ("locfacmac", "facmac", "lomaq", "qmix")
    kappas: tuple[int, ...] = (1,)
    seeds: tuple[int, ...] = (0, 1, 2)
    steps: int = 200_000
    train: dict[str, Any] = field(default_factory=lambda: {"threads": 1})
    # named sets of TrainConfig overrides, each a dimension of the grid: every cell runs once
    # per setting (an ablation of learner options, or {paper: {profile: paper}} beside the defaults)
    settings: dict[str, dict[str, Any]] = field(default_factory=lambda: {DEFAULT_SETTING: {}})
    evaluation: EvaluationSettings = EvaluationSettings()

    def validate(self) -> None:
        if not is_label(self.name):
            raise InvalidInput(f"study: name must be a label of letters, digits, - and _, got {self.name!r}")
        if not self.envs:
            raise InvalidInput("study: envs is empty; name at least one environment")
        for entry in self.envs:
            entry.validate()
        keys = [e.key for e in self.envs]
        if len(set(keys)) != len(keys):
            raise InvalidInput(f"study: env labels must differ, got {keys}; give each entry a label")
        for section in (self.discovery, self.partitions, self.evaluation):
            section.validate()
        if not self.algorithms:
            raise InvalidInput("study: algorithms is empty")
        for name in self.algorithms:
            algorithm(name)
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise InvalidInput(f"study: seeds must be distinct and at least one, got {list(self.seeds)}")
        for seed in self.seeds:
            if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
                raise InvalidInput(f"study: seeds must be integers >= 0, got {seed!r}")
        if not self.kappas or any(
            isinstance(k, bool) or not isinstance(k, int) or k < 0 for k in self.kappas
        ):
            raise InvalidInput(f"study: kappas must be integers >= 0, got {list(self.kappas)}")
        positive_int("study", "steps", self.steps)
        check_train_overrides(self.train, "study")
        if not isinstance(self.settings, dict) or not self.settings:
            raise InvalidInput(
                f"study: settings must be a non-empty mapping of label -> train overrides, got {self.settings!r}"
            )
        for label, overrides in self.settings.items():
            if not is_label(label):
                raise InvalidInput(f"study settings: label {label!r}: use letters, digits, - and _ only")
            check_train_overrides(overrides, f"study setting {label}")
        # every cell's training settings and fixed partitions, checked now rather than after
        # discovery has run
        for entry in self.envs:
            env = make_env(entry.name, **entry.args)
            for _, spec in self.partitions.references:
                resolve_partition(spec, env)
            hops_on_truth = not self.discovery.enabled or self.partitions.graph == "true"
            if hops_on_truth and env.true_graph() is None and max(self.kappas) > 0:
                raise InvalidInput(
                    f"study env {entry.key}: {entry.name} has no known dependency graph to count kappa "
                    "hops on; enable discovery (and partitions.graph: discovered) or set kappas: [0]"
                )
            if self.discovery.enabled:
                try:
                    check_action_play(self.discovery.config_for(entry), env)
                except InvalidInput as error:
                    raise InvalidInput(f"study env {entry.key}: {error}") from None
            for alg in self.algorithms:
                try:
                    check_action_space(env, alg)
                except InvalidInput as error:
                    raise InvalidInput(
                        f"study env {entry.key}: {str(error).removeprefix('train: ')}"
                    ) from None
            for alg, overrides in ((a, o) for a in self.algorithms for o in self.settings.values()):
                resolve_train_config(
                    {
                        **self.train,
                        **entry.train,
                        **overrides,
                        "env": entry.name,
                        "env_args": dict(entry.args),
                        "alg": alg,
                        "steps": entry.steps or self.steps,
                    }
                )
        free = [a for a in self.algorithms if ALGORITHMS[a].partition is None]
        if free and not (self.partitions.fixed or (self.discovery.enabled and self.partitions.top)):
            raise InvalidInput(
                f"study: {', '.join(free)} need partitions; set partitions.top with discovery "
                "enabled, or partitions.fixed"
            )

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def spec_label(spec: str) -> str:
    """A directory-safe label for a SPEC: ``groups``, ``parts/partitions.json#2`` -> ``partitions-2``."""
    name, _, index = spec.partition("#")
    return re.sub(r"[^A-Za-z0-9_-]+", "-", Path(name).stem + (f"-{index}" if index else ""))


def is_label(text: object) -> bool:
    return isinstance(text, str) and text.replace("-", "").replace("_", "").isalnum()


def check_train_overrides(overrides: dict[str, Any], owner: str) -> None:
    if not isinstance(overrides, dict):
        raise InvalidInput(f"{owner}: train must be a mapping of TrainConfig fields")
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    for key in overrides:
        if key in CELL_FIELDS:
            raise InvalidInput(
                f"{owner}: train.{key} is set per cell by the study; use the study's own fields"
            )
        if key not in names:
            raise InvalidInput(f"{owner}: unknown train setting {key!r}")


def study_from_mapping(data: dict[str, Any], owner: str = "study") -> StudyConfig:
    """A validated StudyConfig from a (YAML) mapping of overrides."""
    if not isinstance(data, dict):
        raise InvalidInput(f"{owner}: expected a mapping of study fields")
    data = dict(data)
    sections = {
        "discovery": DiscoverySettings,
        "partitions": PartitionSettings,
        "evaluation": EvaluationSettings,
    }
    for key, cls in sections.items():
        if key in data:
            if not isinstance(data[key], dict):
                raise InvalidInput(f"{owner}: {key} must be a mapping")
            value = dict(data[key])
            for listed in ("fixed", "methods"):
                if isinstance(value.get(listed), list):
                    value[listed] = tuple(value[listed])
            data[key] = config_from_overrides(cls, value, f"{owner} {key}")
    if "envs" in data:
        entries = data["envs"]
        if not isinstance(entries, list):
            raise InvalidInput(f"{owner}: envs must be a list of env names or mappings")
        data["envs"] = tuple(
            config_from_overrides(EnvEntry, {"name": e} if isinstance(e, str) else e, f"{owner} env")
            for e in entries
        )
    for key in ("algorithms", "kappas", "seeds"):
        if key in data:
            if not isinstance(data[key], list):
                raise InvalidInput(f"{owner}: {key} must be a list")
            data[key] = tuple(data[key])
    if "train" in data:
        data["train"] = (
            {**StudyConfig().train, **data["train"]} if isinstance(data["train"], dict) else data["train"]
        )
    return config_from_overrides(StudyConfig, data, owner)


def load_study(
    preset: str | None = None, path: str | None = None, overrides: dict[str, Any] | None = None
) -> StudyConfig:
    """The study of a preset name or a YAML file (exactly one of them), with fields replaced
    by ``overrides``: a top-level field (``locfac study --set steps=100000``) or, dotted,
    one field of a section (``--set partitions.top=1``, ``--set train.num_envs=16``)."""
    if (preset is None) == (path is None):
        raise InvalidInput("locfac study: give exactly one of --preset and --config")
    if preset is not None:
        file = PRESETS / f"{preset}.yaml"
        if not file.is_file():
            raise InvalidInput(f"unknown preset {preset!r}; presets are {', '.join(preset_names())}")
        data, owner = read_yaml_mapping(file, f"preset {preset}", "study fields"), f"preset {preset}"
    else:
        data, owner = read_yaml_mapping(path, "--config", "study fields"), f"--config {path}"
    if overrides and isinstance(data, dict):
        data = with_overrides(data, overrides)
    return study_from_mapping(data, owner)


def with_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``data`` with each ``overrides`` key replaced; ``section.field`` sets one field of a section."""
    data = dict(data)
    for key, value in overrides.items():
        section, dot, name = key.partition(".")
        if not dot:
            data[key] = value
            continue
        if section not in SECTIONS or not name or "." in name:
            raise InvalidInput(
                f"--set {key}: a dotted setting is SECTION.FIELD with SECTION one of {', '.join(SECTIONS)}"
            )
        current = data.get(section, {})
        if not isinstance(current, dict):
            raise InvalidInput(f"--set {key}: {section} must be a mapping")
        data[section] = {**current, name: value}
    return data
