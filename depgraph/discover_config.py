"""The settings of one discovery run (``locfac discover``), their defaults, and the checks
that need only the settings and the env.

:func:`discover_config` fills what the user left out from the env's
``discover_defaults`` (``locfacmac.envs.registry``), then the defaults derived from other
settings; ``depgraph.discovery`` runs it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from depgraph.significance import ALPHA
from groundwork.configs import config_from_overrides, is_real, nonnegative_int, positive_float, positive_int
from groundwork.errors import InvalidInput
from locfacmac.envs import env_config, env_spec, has_continuous_actions, make_env
from locfacmac.learners import learner_kind
from locfacmac.train_config import TrainConfig, check_device

MODES = ("batched", "sequential", "rollout")
# "row" puts every agent's influences on one scale: xi_ij / max_k xi_ik, the share of the
# strongest influence on agent i that j has.  Raw xi compares agents whose values move on
# very different scales (a hallway group that scores 20 times less often has its whole
# row 100 times smaller), so a global threshold or ranking sees only the loud rows.
NORMALISE = ("none", "row")
PAIR_POLICIES = ("greedy", "uniform")
GHOSTS = ("batch", "fixed")  # where a placebo's ghost comes from (``depgraph.critic_mode``)
# Which pairs the critic modes train a critic for: every ordered pair ("none"), or those a
# screen by counterfactual rollouts leaves standing ("rollout", for envs whose copies can
# be saved and restored); "auto" screens teams of SCREEN_FROM agents or more where the env
# can copy itself.  N(N-1) critics cost quadratically: 156 at 12 carts took about 45
# minutes, and their Holm family of 132 tests let a false pair through on one null seed of
# five and left the hallway's weakest true pairs under the cut on two of five; screened,
# the 12-cart null was 0 on 5 of 5 and every true hallway pair significant on 5 of 5
# (BENCHMARKS.md, "The critic modes' floor").  Above LARGE_ABOVE agents a team is large:
# the group design, fewer rows.
SCREENS = ("auto", "none", "rollout")
SCREEN_FROM = 12
LARGE_ABOVE = 12
# Each pair-critic update's drawn steps on large teams (BENCHMARKS.md, "Critic discovery at
# scale"): on 48 carts 512 took 258-302 s (f1 0.98 and 0.93 on seeds 0-1), 1,024 614 s
# (f1 0.99 on seed 1); every step of a batch (about 2,000) costs 4x 512
PAIR_ROWS = 512
# and a faster pair critic there: at 512 rows the critics of 48 carts were still short of
# their edges after 40k steps (seed 2: f1 0.76 at the env's rate 0.001, 0.98 at 0.003)
PAIR_LR_SCALE = 3.0
# How rollout mode intervenes: on one agent at a time ("one", ``depgraph.rollouts``: N
# times the env steps of one agent's test) or on random groups at once ("group",
# ``depgraph.group_rollouts``: every pair from the same copies); "auto" takes groups in
# rollout mode above LARGE_ABOVE agents, and one at a time for the critic modes' screen,
# whose cut was measured with it (BENCHMARKS.md, "Rollout discovery at 100 agents").
ROLLOUT_DESIGNS = ("auto", "one", "group")
LEARNER_EPSILON_FINISH = TrainConfig.__dataclass_fields__["epsilon_finish"].default
CONTINUOUS_DEFAULTS = {"pair_policy": "uniform", "epsilon_finish": 1.0}
# Sampled actions per state on continuous envs, by mode (BENCHMARKS.md, "Continuous
# actions"): rollouts cost little per sample (5: f1 1 on 5 of 5 seeds of 6 carts and of bcn,
# under 11 s); the critics evaluate every sample in their targets and every pair of
# samples in xi, and 2 found the 4-cart line as 5 did (within / across 4.2 against 4.3)
# in 0.44x the time.
ACTION_SAMPLES = {"rollout": 5, "batched": 2, "sequential": 2}


@dataclass(frozen=True, kw_only=True)
class DiscoverConfig:
    """Build it with :func:`discover_config`, which fills the fields without a default."""

    env: str = "multi_cartpole"
    env_args: dict[str, Any] = field(default_factory=dict)
    steps: int = 40_000  # env steps of data collection (per pair in sequential mode)
    seed: int = 0
    num_envs: int = 8
    mode: str = "batched"
    threshold: str = "otsu"
    symmetrise: str = "max"
    batch_size: int = 32
    lr: float = 0.0005
    # the learners' and pair critics' discount.  0.99 rather than 0.9 on multi-cart-pole: a push
    # moves a neighbour's return over tens of steps, so a long horizon raises the neighbours'
    # xi relative to the own-action spread (by simulation, neighbour / own: 1/5-1/9 at 0.99,
    # 1/30-1/70 at 0.9)
    gamma: float = 0.99
    hidden: int = 64
    epsilon_anneal_steps: int  # default: half of ``steps``
    epsilon_finish: float  # default: the learners' 0.05; 1.0 keeps every action uniform
    buffer_episodes: int = 2000
    updates_per_iteration: int = 4  # learner and pair-critic updates per collected batch of episodes
    pair_updates: int = 1  # pair-critic updates (each on a fresh replay batch) per learner update
    pair_lr: float  # default: lr
    pair_target_rate: float  # the pair critics' soft target update; default: the learners' 0.01
    pair_policy: str = "greedy"  # next actions in the pair target: "greedy" (the learners') or "uniform"
    pair_last_action: bool = True  # the pair critics also see each agent's last action (False: observations)
    # false: the pair targets bootstrap through the episode's end as through a truncation.  A
    # diagnostic: where the team's episode ends when its last agent does, agent j's action can
    # end i's episode, so it moves i's target wherever i's value after its own end is not
    # exactly 0, a path that a placebo's ghost lacks (BENCHMARKS.md, "The critic modes' floor")
    pair_stop_at_end: bool = True
    xi_batches: int = 8  # replay batches averaged into xi at each of the xi_checkpoints
    xi_checkpoints: int = 1  # xi is averaged over this many points evenly spread over the second half
    # share of the replay kept for episodes in which some agent was rewarded (0: a plain ring);
    # where rewards are rare, the few episodes that show them must outlive their turn
    reward_reserve: float = 0.0
    normalise: str = "none"  # "row": each row of xi divided by its largest entry (see NORMALISE)
    threads: int = 1
    device: str = "cpu"  # "cuda" where torch sees a GPU: envs, buffer, learners and critics live there
    # rollout mode (``steps``, the learners and the critics do not apply): sampled states,
    # worlds per value of an agent's first action, and steps rolled forward from each state
    rollout_states: int = 256
    rollout_repeats: int = 2  # at least 2: the noise floor compares two halves of them
    rollout_horizon: int = 20
    rollout_design: str = "auto"  # see ROLLOUT_DESIGNS
    # the group design: sampled states, worlds per state, changed copies per world, and
    # the agents a changed copy moves on average (q = group_size / N, at most 0.3)
    group_states: int = 2048
    group_worlds: int = 4
    group_copies: int = 8
    group_size: float = 10.0
    # the family-wise error rate at which an edge must clear its noise floor to be kept;
    # 1 keeps whatever the threshold keeps
    alpha: float = ALPHA
    # the critic modes: a placebo critic beside every pair critic, the noise floor
    # (``depgraph.critic_mode``); false trains the pair critics alone, at about half the cost
    critic_floor: bool = True
    placebos_per_agent: int = 2  # the critic modes' placebos per agent (at least 2 for a level per row)
    # where a placebo's ghost comes from (``depgraph.critic_mode``): "batch", another episode
    # of each replay batch, or "fixed", one partner episode for as long as both are held
    ghosts: str = "batch"
    screen: str = "auto"  # see SCREENS
    # a screened pair gets a critic where its rollout p-value (uncorrected) is at most this:
    # loose, so that the critics, not the screen, decide which edges stand
    screen_p: float = 0.2
    # steps of each replay batch a pair-critic update reads, drawn at random (0: every step).
    # Default 0 up to LARGE_ABOVE agents, else PAIR_ROWS
    pair_rows: int
    # continuous actions: the values of a_i and of a_j sampled per state (uniform in the
    # bounds), in rollout mode and for the pair critics' xi and uniform targets alike.
    # Default 5 in rollout mode, 2 for the critics (ACTION_SAMPLES, measured)
    action_samples: int

    def validate(self) -> None:
        for key in (
            "steps",
            "num_envs",
            "batch_size",
            "hidden",
            "buffer_episodes",
            "xi_batches",
            "xi_checkpoints",
            "threads",
            "updates_per_iteration",
            "pair_updates",
            "rollout_states",
            "rollout_repeats",
            "rollout_horizon",
            "group_states",
            "group_worlds",
            "group_copies",
            "action_samples",
            "placebos_per_agent",
        ):
            positive_int("discover", key, getattr(self, key))
        nonnegative_int("discover", "pair_rows", self.pair_rows)
        if self.screen not in SCREENS:
            raise InvalidInput(f"discover: screen must be one of {', '.join(SCREENS)}, got {self.screen!r}")
        if self.screen == "auto":
            raise InvalidInput(
                'discover: screen "auto" is resolved by discover_config(); build the config there'
            )
        if self.rollout_design not in ROLLOUT_DESIGNS:
            raise InvalidInput(
                f"discover: rollout_design must be one of {', '.join(ROLLOUT_DESIGNS)}, got {self.rollout_design!r}"
            )
        if self.rollout_design == "auto":
            raise InvalidInput(
                'discover: rollout_design "auto" is resolved by discover_config(); build the config there'
            )
        positive_float("discover", "group_size", self.group_size)
        if not is_real(self.screen_p) or not 0 < self.screen_p <= 1:
            raise InvalidInput(f"discover: screen_p must be a number in (0, 1], got {self.screen_p!r}")
        if self.rollout_repeats < 2:
            raise InvalidInput(
                f"discover: rollout_repeats must be at least 2 (the noise floor compares two halves of the "
                f"worlds), got {self.rollout_repeats}"
            )
        if not isinstance(self.pair_stop_at_end, bool):
            raise InvalidInput(
                f"discover: pair_stop_at_end must be true or false, got {self.pair_stop_at_end!r}"
            )
        if not isinstance(self.critic_floor, bool):
            raise InvalidInput(f"discover: critic_floor must be true or false, got {self.critic_floor!r}")
        if self.critic_floor and self.batch_size < 2 and self.mode != "rollout":
            raise InvalidInput(
                "discover: critic_floor needs batch_size of at least 2 (each placebo critic reads "
                "another episode of its batch), or set critic_floor=false"
            )
        if not is_real(self.alpha) or not 0 < self.alpha <= 1:
            raise InvalidInput(f"discover: alpha must be a number in (0, 1], got {self.alpha!r}")
        positive_float("discover", "lr", self.lr)
        positive_float("discover", "pair_lr", self.pair_lr)
        if not is_real(self.pair_target_rate) or not 0 < self.pair_target_rate <= 1:
            raise InvalidInput(f"discover: pair_target_rate must be in (0, 1], got {self.pair_target_rate!r}")
        if not is_real(self.gamma) or not 0 <= self.gamma <= 1:
            raise InvalidInput(f"discover: gamma must be a number in [0, 1], got {self.gamma!r}")
        if self.ghosts not in GHOSTS:
            raise InvalidInput(f"discover: ghosts must be one of {', '.join(GHOSTS)}, got {self.ghosts!r}")
        if self.pair_policy not in PAIR_POLICIES:
            raise InvalidInput(
                f"discover: pair_policy must be one of {', '.join(PAIR_POLICIES)}, got {self.pair_policy!r}"
            )
        if not is_real(self.epsilon_finish) or not 0 <= self.epsilon_finish <= 1:
            raise InvalidInput(
                f"discover: epsilon_finish must be a number in [0, 1], got {self.epsilon_finish!r}"
            )
        if not is_real(self.reward_reserve) or not 0 <= self.reward_reserve < 1:
            raise InvalidInput(
                f"discover: reward_reserve must be a share in [0, 1), got {self.reward_reserve!r}"
            )
        if self.normalise not in NORMALISE:
            raise InvalidInput(
                f"discover: normalise must be one of {', '.join(NORMALISE)}, got {self.normalise!r}"
            )
        if self.mode not in MODES:
            raise InvalidInput(f"discover: mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        positive_int("discover", "epsilon_anneal_steps", self.epsilon_anneal_steps)
        check_device(self.device, "discover")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise InvalidInput(f"discover: seed must be an integer, got {self.seed!r}")
        if not isinstance(self.env_args, dict):
            raise InvalidInput(f"discover: env_args must be a mapping of env settings, got {self.env_args!r}")
        env_config(self.env, **self.env_args)


def discover_config(overrides: dict[str, Any]) -> DiscoverConfig:
    """The config of ``overrides`` over the env's ``discover_defaults`` (``locfacmac.envs.registry``)
    over the dataclass defaults, with the derived defaults filled in.  A None means "not
    given" (``--steps`` left out)."""
    given = {k: v for k, v in overrides.items() if v is not None}
    env = given.get("env", DiscoverConfig.env)
    env_defaults = env_spec(env).discover_defaults if isinstance(env, str) else {}
    env_args = given.get("env_args", {})
    if isinstance(env, str) and isinstance(env_args, dict) and has_continuous_actions(env, **env_args):
        env_defaults = {**env_defaults, **CONTINUOUS_DEFAULTS}  # the only play critics can value there
    config = {**env_defaults, **given}
    config = {**config, **team_defaults(env, env_args, config, given)}
    steps = config.get("steps", DiscoverConfig.steps)
    derived = {
        "epsilon_anneal_steps": max(steps // 2, 1) if isinstance(steps, int) else steps,
        "epsilon_finish": LEARNER_EPSILON_FINISH,
        "pair_lr": config.get("lr", DiscoverConfig.lr),
        "pair_target_rate": learner_kind("value").train_defaults["target_update_rate"],
        "action_samples": ACTION_SAMPLES.get(config.get("mode", DiscoverConfig.mode), 2),
    }
    return config_from_overrides(DiscoverConfig, {**derived, **config}, "discover")


def team_defaults(env: Any, env_args: Any, config: dict[str, Any], given: dict[str, Any]) -> dict[str, Any]:
    """What follows the team's size, where the user's ``given`` settings leave it open:
    ``screen`` and ``rollout_design`` "auto" resolved (so the saved settings say what ran),
    ``pair_rows``, and on
    large teams :data:`PAIR_LR_SCALE` times the pair critics' rate that ``config`` (the env's
    defaults and the user's) gives.  One copy of the env is built only where one is open."""
    screen = config.get("screen", DiscoverConfig.screen)
    design = config.get("rollout_design", DiscoverConfig.rollout_design)
    if "auto" not in (screen, design) and {"pair_rows", "pair_lr"} <= set(given):
        return {}
    if not isinstance(env, str) or not isinstance(env_args, dict):  # validate() names the bad setting
        return {"screen": "none", "rollout_design": "one", "pair_rows": config.get("pair_rows", 0)}
    probe = make_env(env, num_envs=1, **env_args)
    large = probe.n_agents > LARGE_ABOVE
    filled: dict[str, Any] = {}
    if screen == "auto":
        screened = probe.n_agents >= SCREEN_FROM and probe.copy_state is not None
        filled["screen"] = "rollout" if screened else "none"
    if design == "auto":
        rollout_mode = config.get("mode", DiscoverConfig.mode) == "rollout"
        filled["rollout_design"] = "group" if large and rollout_mode else "one"
    if "pair_rows" not in config:
        filled["pair_rows"] = PAIR_ROWS if large else 0
    rate = config.get("pair_lr", config.get("lr", DiscoverConfig.lr))
    if large and "pair_lr" not in given and is_real(rate):
        filled["pair_lr"] = PAIR_LR_SCALE * rate
    return filled


def check_action_play(config: DiscoverConfig, env: Any) -> None:
    """Continuous actions have no greedy action for the pair critics to bootstrap from:
    there, critic mode needs uniform play valued as such (its defaults on such envs)."""
    if (
        env.continuous
        and config.mode != "rollout"
        and (config.pair_policy != "uniform" or config.epsilon_finish < 1)
    ):
        raise InvalidInput(
            f"discover: {config.env} has continuous actions ({env.action_text()}), where the pair "
            "critics value uniform play only: set pair_policy=uniform and epsilon_finish=1 (their "
            f"defaults there), not {config.pair_policy} and {config.epsilon_finish:g}"
        )


def check_screen(config: DiscoverConfig, env: Any) -> None:
    """A rollout screen restores saved copies of the env: it needs an env that declares them."""
    if config.mode != "rollout" and config.screen == "rollout" and env.copy_state is None:
        raise InvalidInput(
            f"discover: screen=rollout needs an env whose copies can be saved and restored, and "
            f"{config.env} declares no copy_state: set screen=none (a critic for every pair)"
        )
