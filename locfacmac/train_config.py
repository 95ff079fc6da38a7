"""The typed config of one training run, resolved once from the user's overrides.

:func:`resolve_train_config` is the one place defaults are decided.  Layers, lowest first:

1. the field defaults below: the paper's table (Section V-B) where it gives one value for
   every environment;
2. :data:`FALLBACK_ENV_DEFAULTS`, for an environment that declares no settings of its own;
3. the environment's ``train_defaults`` (the paper's per-env column: epsilon anneal time,
   batch size, critic/mixer learning rate; ``locfacmac.envs.registry``);
4. the learner's ``train_defaults`` (``locfacmac.learners.LEARNERS``: the soft target rate);
5. the profile's layer.  ``recipe`` (the default): :data:`RECIPE`, one way to learn for
   every env, built in or brought (BENCHMARKS.md, "Learning out of the box"), then the
   learner's ``recipe_defaults`` (the on-policy learner's rollout and rates: its loop
   learns from each rollout once, so the replay settings do not apply).  ``tuned``:
   :data:`TUNED_DEFAULTS`, then the learner's and the env's ``tuned_defaults``, the
   per-env profiles measured best before the recipe (BENCHMARKS.md, "Learning").
   ``paper``: nothing (the paper's table);
6. the algorithm's fixed partition and kappa (``locfacmac.algorithms``), else kappa 1 and
   the partition ``groups`` where the env has reward groups, ``singletons`` otherwise;
7. the user's overrides (``--config``, the options, ``--set``).

The partition and the graph are parsed into typed specs there too, so a
:class:`TrainConfig` always holds concrete values: no field is ``None`` or a sentinel
waiting to be filled.  ``to_dict`` gives the plain form written to ``config.yaml`` and
checkpoints; :func:`train_config_from_dict` reads it back.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import torch

from groundwork.configs import (
    config_from_overrides,
    is_real,
    nonnegative_float,
    nonnegative_int,
    positive_float,
    positive_int,
)
from groundwork.errors import InvalidInput
from locfacmac.algorithms import FREE_PARTITION, algorithm
from locfacmac.envs.registry import env_config, env_spec, has_continuous_actions, make_env
from locfacmac.learners import CONTINUOUS_LEARNERS, learner_kind
from locfacmac.learners.inputs import TIME_INPUTS
from locfacmac.mixer import MIXER_READS, OUTSIDE_BLOCKS
from locfacmac.networks import AGENT_NETS
from locfacmac.run_logs import check_logger
from partitioning.spec import GraphSpec, PartitionSpec

# The Hallway column of the paper's table, for environments that bring no settings.
FALLBACK_ENV_DEFAULTS: dict[str, Any] = {
    "epsilon_anneal_steps": 100_000,
    "batch_size": 64,
    "critic_lr": 0.0005,
}
OPTIMISERS = ("adam", "rmsprop")
EXPLORATIONS = ("agent", "block")
PROFILES = ("recipe", "tuned", "paper")
# The recipe: how to learn, the same for every env and learner.  It is what the tuned
# profiles of multi_cartpole and bcn had in common, with the replay ratio that did best of
# three screens on VMAS navigation, a task nobody tuned (BENCHMARKS.md, "Learning out of
# the box"): one feed-forward net shared by the agents with their ids, the episode's
# progress as an input, updates on 64 pieces of 16 steps at a fixed replay ratio of 40 per
# 1,000 env steps (short early episodes get few updates; at 20 per 1,000 discrete
# navigation reached 0.18 per agent at best in 100k steps, random play -0.44), a faster
# critic and exploration annealed over 30k steps.  Monotonic critic mixers: signed ones
# left continuous bcn at random play and discrete navigation at 0.37 per agent (0.90), yet
# the 2 x 2 hallway needs them: with monotonic ones its tuned profile stays at "everyone
# walks" on 5 of 5 seeds (BENCHMARKS.md, "The recipe on the built-in envs").  An env's
# own train_defaults still set what belongs to the task (its episode limit, its copies).
# Each learner's recipe_defaults add what is its own: the actor-critics' soft target rate
# of 0.05 (locfacmac.learners), the on-policy learner's loop.
# A user who sets updates_per_iteration alone gets that loop (updates_per_kstep 0).
RECIPE: dict[str, Any] = {
    "agent_net": "mlp",
    "share_params": True,
    "agent_id": True,
    "time_input": "fraction",
    "chunk_len": 16,
    "batch_size": 64,
    "updates_per_kstep": 40.0,
    "critic_lr": 0.003,
    "epsilon_anneal_steps": 30_000,
    "monotonic_mixer": True,
}
# The recipe for large teams (BENCHMARKS.md, "Locality at scale").  Its 64 pieces carry
# 64 x N agent-rows into every update, so at a fixed replay ratio the work per env step
# grows with N; above RECIPE_TEAM agents the pieces per update shrink to keep the 64
# pieces of a 12-agent team's agent-rows (down to 8 pieces), the block mixers read their
# neighbourhood's observations instead of the global state (whose size grows with N, in
# each of the N mixers), and the replay holds as many agent-steps as a 12-agent team's
# (5,000 episodes of 100 carts would hold about 7.8 GB).  At 48 carts 16 pieces reached
# 90% of the reference at 60k steps, where 64 had reached 72% at 125k in the same wall
# time; at 100 carts training runs at 147 env steps/s against 23.  (The soft target rate
# of 0.05 that these teams needed, where the discrete actor-critic's 0.5 left bcn 6 x 6 seed
# 0 at 56% of the reference in 500k steps and 48 carts seed 2 diverged, is now the
# recipe's at every size: locfacmac.learners' recipe_defaults.)
RECIPE_TEAM = 12
RECIPE_LEAST_PIECES = 8
BUFFER_EPISODES = 5000  # the replay's size in episodes


def recipe_for_team(n_agents: int, buffer_episodes: int) -> dict[str, Any]:
    """The recipe's settings that change with the team's size (none for 12 agents or fewer)."""
    if n_agents <= RECIPE_TEAM:
        return {}
    return {
        "batch_size": max(RECIPE_LEAST_PIECES, round(RECIPE["batch_size"] * RECIPE_TEAM / n_agents)),
        "mixer_reads": "neighbourhood",
        "buffer_episodes": max(RECIPE["batch_size"], round(buffer_episodes * RECIPE_TEAM / n_agents)),
    }


# The tuned profile's settings for every env and learner (BENCHMARKS.md, "Learning"):
# the time in every net's inputs, because the tasks are time-limited (without it a critic's
# target is not a function of its inputs, and a waiting convention cannot be expressed).
# What else paid off differed by task, so it lies in the envs' and learners' tuned_defaults.
TUNED_DEFAULTS: dict[str, Any] = {"time_input": "fraction_onehot"}


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """Everything that decides a training run's result (timing aside).  Build it with
    :func:`resolve_train_config`; the fields without a default are filled there."""

    env: str
    env_args: dict[str, Any] = field(default_factory=dict)
    alg: str = "locfacmac"
    # which defaults lie beneath the user's settings: "recipe", "tuned" or "paper" (the module docstring)
    profile: str = "recipe"
    partition: PartitionSpec
    graph: GraphSpec = GraphSpec()  # the graph kappa hops are counted on; default the env's true graph
    kappa: int  # hop radius of the block neighbourhoods
    steps: int = 200_000  # env steps (summed over parallel copies)
    seed: int = 0
    num_envs: int = 8  # episodes collected side by side per iteration
    # torch CPU threads.  1: on these small nets a second thread gains little on an idle
    # machine and OpenMP's spinning wait collapses when the cores are busy (BENCHMARKS.md,
    # "Threads under load"); results repeat for a fixed count
    threads: int = 1
    device: str = (
        "cpu"  # "cuda" (or "cuda:N") where torch sees a GPU: envs, buffer and networks all live there
    )

    gamma: float = 0.99
    td_lambda: float = 0.2
    target_update_rate: float  # soft update after every learner update
    epsilon_start: float = 1.0
    epsilon_finish: float = 0.05
    epsilon_anneal_steps: int
    # who epsilon picks to explore: each agent on its own ("agent", the paper's) or each
    # block of the partition, its members on the same steps ("block": joint deviations)
    exploration: str = "agent"
    batch_size: int  # episodes per update
    critic_lr: float  # critic and mixer (value learner: agent nets and mixer)
    actor_lr: float = 0.0025
    optimiser: str = "adam"
    grad_norm_clip: float = 10.0
    buffer_episodes: int = BUFFER_EPISODES
    updates_per_iteration: int = 1
    # 0: learn from whole episodes (the paper).  L > 0: learn from batch_size pieces of L
    # steps (R2D2-style), each with up to burn_in earlier steps that only warm up the GRU
    chunk_len: int = 0
    # > 0: updates per 1000 env steps (a fixed replay ratio, so short early episodes get
    # few updates); 0: updates_per_iteration after every iteration (the paper's loop)
    updates_per_kstep: float = 0.0
    burn_in: int = 0
    learn_start_episodes: int = (
        0  # episodes held before updates begin; 0: batch_size (whole episodes) / num_envs (pieces)
    )

    hidden: int = 64  # actor / agent Q-net GRU width
    critic_hidden: int = 64
    critic_last_action: bool = True  # critics see the last action too (FACMAC's obs_last_action)
    mixing_embed: int = 32
    hypernet_embed: int = 64
    share_params: bool = False  # the paper shares nothing
    agent_id: bool = False  # append a one-hot agent id to agent inputs
    # time features of the step in the agents', critics' and mixers' inputs: none, fraction
    # (t / episode_limit), onehot or fraction_onehot (locfacmac.learners.inputs)
    time_input: str = "none"
    # the actor-critic learner's critic mixers: true (monotonic in every Q_i), false (signed
    # weights) or "outside_blocks" (signed only within a block of two or more members:
    # locfacmac.mixer's within_blocks)
    monotonic_mixer: bool | str = True
    # what the block mixers' hypernetworks read: "state", the global state (the paper), or
    # "neighbourhood", the observations of N_kappa(J), whose cost per row stays linear in N
    # (locfacmac.mixer); the on-policy learners' values read what their algorithm says
    mixer_reads: str = "state"
    # Weighted QMIX's optimistic weighting: TD errors where the target is below the
    # estimate weigh this much (1: the plain TD loss); both learners
    optimistic_weight: float = 1.0
    agent_net: str = "gru"  # per-agent actor / Q-net: "gru" (the paper's) or "mlp" (feed-forward)
    gumbel_temperature: float = 1.0
    actor_logit_reg: float = 0.001  # FACMAC's penalty on the actor's squared logits
    # continuous actions (the deterministic actor-critic learner): Gaussian exploration noise
    # whose standard deviation, a share of the action bound, anneals like epsilon
    noise_start: float = 0.3
    noise_finish: float = 0.05
    noise_clip: float = 0.0  # the exploration noise clipped to this share of the bound; 0: not clipped
    # target policy smoothing (TD3): noise of this standard deviation (share of the bound,
    # clipped to target_noise_clip) on the target actors' actions; 0: off, as in FACMAC
    target_noise: float = 0.0
    target_noise_clip: float = 0.5
    # the actor-critics' delayed policy updates (TD3): the actors and their targets step
    # once per policy_delay critic steps; 1: on every update, as in FACMAC
    policy_delay: int = 1
    # the on-policy learner (ippo, mappo, locppo; locfacmac.learners.on_policy): passes over
    # each rollout, minibatches per pass, the surrogate's ratio clip, the value loss's clip
    # (0: none), the entropy bonus, GAE's lambda and the Gaussian policies' initial log std
    ppo_epochs: int = 4
    ppo_minibatches: int = 4
    ppo_clip: float = 0.2
    value_clip: float = 0.2
    entropy_coef: float = 0.01
    gae_lambda: float = 0.95
    log_std_init: float = -0.5

    # besides metrics.csv: "tensorboard" (events where installed), "wandb" (and a W&B run,
    # offline by default) or "none" (locfacmac.run_logs)
    logger: str = "tensorboard"
    log_interval: int = 10_000  # env steps between metrics rows (each with a greedy test)
    test_episodes: int = 32
    checkpoint_interval: int = 50_000

    def validate(self) -> None:
        name = "train"
        spec = algorithm(self.alg)
        check_logger(self.logger)
        if self.profile not in PROFILES:
            raise InvalidInput(f"{name}: profile must be one of {', '.join(PROFILES)}, got {self.profile!r}")
        if not isinstance(self.env_args, dict):
            raise InvalidInput(f"{name}: env_args must be a mapping of env settings, got {self.env_args!r}")
        env_config(self.env, **self.env_args)
        if not isinstance(self.partition, PartitionSpec) or not isinstance(self.graph, GraphSpec):
            raise InvalidInput(f"{name}: partition and graph must be parsed specs; use resolve_train_config")
        if spec.partition is not None and self.partition != PartitionSpec.named(spec.partition):
            raise InvalidInput(
                f"{self.alg} always uses the partition {spec.partition!r}; for other partitions use "
                f"{FREE_PARTITION[spec.learner]}"
            )
        nonnegative_int(name, "kappa", self.kappa)
        if spec.kappa is not None and self.kappa != spec.kappa:
            raise InvalidInput(f"{self.alg} always uses kappa {spec.kappa}, got {self.kappa}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise InvalidInput(f"{name}: seed must be an integer, got {self.seed!r}")
        for key in (
            "steps",
            "num_envs",
            "threads",
            "buffer_episodes",
            "updates_per_iteration",
            "hidden",
            "critic_hidden",
            "mixing_embed",
            "hypernet_embed",
            "log_interval",
            "test_episodes",
            "checkpoint_interval",
            "epsilon_anneal_steps",
            "batch_size",
            "ppo_epochs",
            "ppo_minibatches",
            "policy_delay",
        ):
            positive_int(name, key, getattr(self, key))
        for key in ("chunk_len", "burn_in", "learn_start_episodes"):
            nonnegative_int(name, key, getattr(self, key))
        if self.burn_in and not self.chunk_len:
            raise InvalidInput(f"{name}: burn_in warms up pieces of episodes; it needs chunk_len above 0")
        nonnegative_float(name, "updates_per_kstep", self.updates_per_kstep)
        for key in ("actor_lr", "critic_lr", "grad_norm_clip", "gumbel_temperature"):
            positive_float(name, key, getattr(self, key))
        nonnegative_float(name, "actor_logit_reg", self.actor_logit_reg)
        nonnegative_float(name, "target_noise", self.target_noise)
        positive_float(name, "target_noise_clip", self.target_noise_clip)
        nonnegative_float(name, "noise_clip", self.noise_clip)
        positive_float(name, "ppo_clip", self.ppo_clip)
        nonnegative_float(name, "value_clip", self.value_clip)
        nonnegative_float(name, "entropy_coef", self.entropy_coef)
        if not is_real(self.log_std_init) or not math.isfinite(self.log_std_init):
            raise InvalidInput(f"{name}: log_std_init must be a finite number, got {self.log_std_init!r}")
        for key in (
            "gamma",
            "td_lambda",
            "target_update_rate",
            "epsilon_start",
            "epsilon_finish",
            "noise_start",
            "noise_finish",
            "gae_lambda",
        ):
            value = getattr(self, key)
            if not is_real(value) or not 0 <= value <= 1 or not math.isfinite(value):
                raise InvalidInput(f"{name}: {key} must be a number in [0, 1], got {value!r}")
        if self.target_update_rate == 0:
            raise InvalidInput(f"{name}: target_update_rate must be above 0, or the targets never move")
        if self.agent_net not in AGENT_NETS:
            raise InvalidInput(f"{name}: agent_net must be {' or '.join(AGENT_NETS)}, got {self.agent_net!r}")
        if self.optimiser not in OPTIMISERS:
            raise InvalidInput(
                f"{name}: optimiser must be one of {', '.join(OPTIMISERS)}, got {self.optimiser!r}"
            )
        check_device(self.device, name)
        if self.exploration not in EXPLORATIONS:
            raise InvalidInput(
                f"{name}: exploration must be one of {', '.join(EXPLORATIONS)}, got {self.exploration!r}"
            )
        if self.exploration == "block" and spec.learner == "on_policy":
            raise InvalidInput(
                f"{name}: exploration='block' shares epsilon-greedy's draws within a block, but {self.alg} "
                "explores by sampling its policy; use exploration='agent'"
            )
        if self.exploration == "block" and has_continuous_actions(self.env, **self.env_args):
            raise InvalidInput(
                f"{name}: exploration='block' shares epsilon-greedy's draws within a block, but "
                f"{self.env} here has continuous actions, explored by Gaussian noise; use exploration='agent'"
            )
        if self.time_input not in TIME_INPUTS:
            raise InvalidInput(
                f"{name}: time_input must be one of {', '.join(TIME_INPUTS)}, got {self.time_input!r}"
            )
        if not is_real(self.optimistic_weight) or not 0 < self.optimistic_weight <= 1:
            raise InvalidInput(f"{name}: optimistic_weight must be in (0, 1], got {self.optimistic_weight!r}")
        if not (isinstance(self.monotonic_mixer, bool) or self.monotonic_mixer == OUTSIDE_BLOCKS):
            raise InvalidInput(
                f'{name}: monotonic_mixer must be true, false or "{OUTSIDE_BLOCKS}", got {self.monotonic_mixer!r}'
            )
        if self.monotonic_mixer is not True and spec.learner == "value":
            raise InvalidInput(
                f"{name}: {self.alg} acts by the argmax of its agents' Q-values, which needs a monotonic "
                f"mixer; monotonic_mixer={json.dumps(self.monotonic_mixer)} is for facmac and locfacmac"
            )
        if self.mixer_reads not in MIXER_READS:
            raise InvalidInput(
                f"{name}: mixer_reads must be one of {', '.join(MIXER_READS)}, got {self.mixer_reads!r}"
            )
        for key in ("share_params", "agent_id", "critic_last_action"):
            if not isinstance(getattr(self, key), bool):
                raise InvalidInput(f"{name}: {key} must be true or false, got {getattr(self, key)!r}")

    def to_dict(self) -> dict[str, Any]:
        """The plain form (``config.yaml``, checkpoints): the specs as ``parse`` reads them."""
        plain = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        plain["env_args"] = dict(self.env_args)
        plain["partition"] = self.partition.to_plain()
        plain["graph"] = self.graph.to_plain()
        return plain


def acting_learner(learner: str, env: str, env_args: dict[str, Any]) -> str:
    """The learner that trains: ``learner``, or its continuous-action counterpart where the
    env's actions are continuous (a value learner stays itself and is refused when the run
    is built, ``locfacmac.training.check_action_space``)."""
    if not has_continuous_actions(env, **env_args):
        return learner
    return CONTINUOUS_LEARNERS.get(learner, learner)


def check_device(device: object, owner: str) -> str:
    """``device`` if torch can put tensors there: "cpu", or "cuda" / "cuda:N" with a GPU."""
    try:
        parsed = torch.device(device) if isinstance(device, str) else None
    except RuntimeError:
        parsed = None
    if parsed is None or parsed.type not in ("cpu", "cuda"):
        raise InvalidInput(f"{owner}: device must be cpu, cuda or cuda:N, got {device!r}")
    if parsed.type == "cuda" and not torch.cuda.is_available():
        raise InvalidInput(
            f"{owner}: device {device!r}: torch sees no GPU here (torch.cuda.is_available() is False)"
        )
    if parsed.type == "cuda" and (parsed.index or 0) >= torch.cuda.device_count():
        raise InvalidInput(f"{owner}: device {device!r}: torch sees {torch.cuda.device_count()} GPU(s)")
    return device


# Fields whose default a layer below the user decides; a None given for one means "not given".
LAYERED = ("kappa", "target_update_rate", "epsilon_anneal_steps", "batch_size", "critic_lr", "partition")


def resolve_train_config(overrides: Mapping[str, Any]) -> TrainConfig:
    """The validated config of ``overrides`` over the layered defaults (see the module docstring)."""
    given = {k: v for k, v in overrides.items() if not (v is None and k in LAYERED)}
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(given) - names)
    if unknown:
        raise InvalidInput(
            f"train: unknown setting {unknown[0]!r}; valid settings are {', '.join(sorted(names))}"
        )
    if "env" not in given:
        raise InvalidInput("train: give env (--env, or env in --config)")
    spec = algorithm(given.get("alg", "locfacmac"))
    env_args = given.get("env_args", {})
    if not isinstance(env_args, dict):
        raise InvalidInput(f"train: env_args must be a mapping of env settings, got {env_args!r}")
    profile = given.get("profile", "recipe")
    if profile not in PROFILES:
        raise InvalidInput(f"train: profile must be one of {', '.join(PROFILES)}, got {profile!r}")
    env = env_spec(given["env"])
    learner = learner_kind(acting_learner(spec.learner, given["env"], env_args))
    tuned = {
        "recipe": {**RECIPE, **learner.recipe_defaults},
        "tuned": {**TUNED_DEFAULTS, **learner.tuned_defaults, **env.tuned_defaults},
        "paper": {},
    }[profile]
    layered: dict[str, Any] = {
        **FALLBACK_ENV_DEFAULTS,
        **env.train_defaults,
        **learner.train_defaults,
        **tuned,
        "kappa": spec.kappa if spec.kappa is not None else 1,
    }
    config = {**layered, **given}
    if "updates_per_iteration" in given and "updates_per_kstep" not in given:
        config["updates_per_kstep"] = 0.0  # the user's own loop, not the recipe's replay ratio
    probe = None  # one copy of the env, built only when a default needs to look at it
    partition = given.get("partition", "auto")
    if spec.partition is not None:
        if partition not in ("auto", spec.partition) and PartitionSpec.parse(
            partition
        ) != PartitionSpec.named(spec.partition):
            raise InvalidInput(
                f"{spec.name} always uses the partition {spec.partition!r}; for other partitions use "
                f"{FREE_PARTITION[spec.learner]}"
            )
        partition = spec.partition
    elif partition == "auto":
        probe = make_env(given["env"], num_envs=1, **env_args)
        partition = "groups" if probe.reward_groups is not None else "singletons"
    if kappa_left_to_default(given, spec.kappa):
        probe = probe or make_env(given["env"], num_envs=1, **env_args)
        if probe.true_graph() is None:
            config["kappa"] = 0  # no graph to count hops on: a first `locfac train --env ENV` still runs
    if profile == "recipe" and config["chunk_len"] > 0:  # the replay learners' pieces, not PPO's rollouts
        probe = probe or make_env(given["env"], num_envs=1, **env_args)
        team = recipe_for_team(probe.n_agents, config.get("buffer_episodes", BUFFER_EPISODES))
        config.update({k: v for k, v in team.items() if k not in given})
    config["partition"] = PartitionSpec.parse(partition)
    config["graph"] = GraphSpec.parse(given.get("graph"))
    return config_from_overrides(TrainConfig, config, "train")


def kappa_left_to_default(given: Mapping[str, Any], fixed: int | None) -> bool:
    """Whether neither the user (kappa, graph) nor the algorithm chose kappa."""
    return "kappa" not in given and "graph" not in given and fixed is None


def kappa_fell_back(overrides: Mapping[str, Any], config: TrainConfig) -> bool:
    """Whether ``resolve_train_config`` made kappa 0 because the env knows no graph (a
    default kappa is 1 otherwise); the command line then says so, :data:`KAPPA_FALLBACK`."""
    given = {k: v for k, v in overrides.items() if not (v is None and k in LAYERED)}
    return config.kappa == 0 and kappa_left_to_default(given, algorithm(config.alg).kappa)


KAPPA_FALLBACK = (
    "note: {env} has no known dependency graph, so kappa is 0 (each block's mixer reads its own "
    "agents); for kappa 1, discover one (locfac discover --env {env} --out DIR) and add --graph "
    "DIR/graph.json --kappa 1"
)


def train_config_from_dict(data: Mapping[str, Any], owner: str) -> TrainConfig:
    """A saved config (``to_dict``'s form, from ``config.yaml`` or a checkpoint) read back."""
    plain = dict(data)
    plain.setdefault("profile", "paper")  # saved before profiles existed: the paper's table
    plain["partition"] = PartitionSpec.parse(plain.get("partition"))
    plain["graph"] = GraphSpec.parse(plain.get("graph"))
    return config_from_overrides(TrainConfig, plain, owner)
