"""The three profiles of training defaults: ``recipe`` (the default, one for every env),
``tuned`` (the per-env profiles before it) and ``paper`` (the paper's table)."""

import pytest

from groundwork.errors import InvalidInput
from locfacmac.train_config import RECIPE, TUNED_DEFAULTS, resolve_train_config, train_config_from_dict


def test_the_paper_profile_is_the_papers_table():
    paper = resolve_train_config({"env": "hallway", "profile": "paper"})
    assert (paper.batch_size, paper.critic_lr, paper.epsilon_anneal_steps) == (64, 0.0005, 100_000)
    assert (paper.agent_net, paper.time_input, paper.chunk_len, paper.share_params) == (
        "gru",
        "none",
        0,
        False,
    )
    assert paper.monotonic_mixer and paper.updates_per_iteration == 1 and paper.target_update_rate == 0.5


@pytest.mark.parametrize(
    ("alg", "monotonic"), [("locfacmac", False), ("facmac", False), ("lomaq", True), ("qmix", True)]
)
def test_the_tuned_profile_keeps_the_learners_and_envs_own_choices(alg, monotonic):
    tuned = resolve_train_config({"env": "hallway", "alg": alg, "profile": "tuned"})
    for key, value in TUNED_DEFAULTS.items():
        assert getattr(tuned, key) == value, key
    assert tuned.monotonic_mixer is monotonic
    assert (tuned.critic_lr, tuned.agent_net) == (0.0005, "gru"), "the env's paper column stays beneath"
    robots = resolve_train_config({"env": "bcn", "alg": alg, "profile": "tuned"})
    assert (robots.agent_net, robots.chunk_len, robots.batch_size, robots.updates_per_iteration) == (
        "mlp",
        10,
        64,
        16,
    )
    assert robots.monotonic_mixer and robots.critic_lr == 0.003 and robots.kappa == 1
    cartpole = resolve_train_config({"env": "multi_cartpole", "alg": alg, "profile": "tuned"})
    assert (cartpole.agent_net, cartpole.chunk_len, cartpole.batch_size, cartpole.time_input) == (
        "mlp",
        16,
        64,
        "none",
    )
    assert cartpole.monotonic_mixer and cartpole.critic_lr == 0.008
    if alg == "locfacmac":  # continuous forces: the same tuning
        forces = resolve_train_config(
            {"env": "multi_cartpole", "env_args": {"actions": "continuous"}, "alg": alg, "profile": "tuned"}
        )
        assert (forces.batch_size, forces.updates_per_iteration, forces.chunk_len) == (64, 32, 16)
        # the deterministic learner's own choice, where the env makes none
        assert resolve_train_config(
            {"env": "bcn", "env_args": {"actions": "continuous"}, "alg": alg, "profile": "tuned"}
        ).monotonic_mixer
        paper = resolve_train_config(
            {"env": "multi_cartpole", "env_args": {"actions": "continuous"}, "alg": alg, "profile": "paper"}
        )
        assert (paper.batch_size, paper.updates_per_iteration) == (128, 1)


ENVS = [
    ("hallway", {}),
    ("multi_cartpole", {}),
    ("bcn", {}),
    ("vmas/navigation", {"n_agents": 3}),
    ("pettingzoo/mpe2.simple_spread_v4", {"N": 3, "local_ratio": 0.5}),
]
# the value learners need discrete actions, so continuous ones go with the actor-critics only
CASES = [(env, args, alg) for env, args in ENVS for alg in ("locfacmac", "facmac", "lomaq", "qmix")] + [
    (env, {"actions": "continuous"}, alg)
    for env in ("multi_cartpole", "bcn")
    for alg in ("locfacmac", "facmac")
]


@pytest.mark.parametrize(("env", "env_args", "alg"), CASES)
def test_the_recipe_is_the_default_and_the_same_for_every_env_and_learner(env, env_args, alg):
    config = resolve_train_config({"env": env, "env_args": env_args, "alg": alg})
    assert config.profile == "recipe"
    for key, value in RECIPE.items():
        assert getattr(config, key) == value, key
    assert config.updates_per_kstep == 40 and config.updates_per_iteration == 1


@pytest.mark.parametrize(
    ("env", "env_args", "pieces", "reads", "replay"),
    [
        ("multi_cartpole", {"n_agents": 12}, 64, "state", 5000),
        ("multi_cartpole", {"n_agents": 24}, 32, "neighbourhood", 2500),
        ("multi_cartpole", {"n_agents": 48}, 16, "neighbourhood", 1250),
        ("multi_cartpole", {"n_agents": 100}, 8, "neighbourhood", 600),
        ("multi_cartpole", {"n_agents": 1000}, 8, "neighbourhood", 64),
        ("bcn", {"rows": 6, "cols": 6}, 21, "neighbourhood", 1667),
        ("hallway", {}, 64, "state", 5000),
    ],
)
def test_the_recipe_keeps_an_updates_and_the_replays_agent_rows_as_the_team_grows(
    env, env_args, pieces, reads, replay
):
    config = resolve_train_config({"env": env, "env_args": env_args})
    assert (config.batch_size, config.mixer_reads, config.buffer_episodes) == (pieces, reads, replay)


def test_a_large_team_keeps_the_users_pieces_and_the_other_profiles_own():
    carts = {"env": "multi_cartpole", "env_args": {"n_agents": 48}}
    own = resolve_train_config({**carts, "batch_size": 64, "mixer_reads": "state"})
    assert (own.batch_size, own.mixer_reads) == (64, "state")
    assert resolve_train_config({**carts, "mixer_reads": "state"}).batch_size == 16
    for profile in ("tuned", "paper"):
        assert resolve_train_config({**carts, "profile": profile}).mixer_reads == "state"
    whole = resolve_train_config({**carts, "chunk_len": 0})  # whole episodes: the pieces rule is off
    assert (whole.batch_size, whole.mixer_reads) == (64, "state")


def test_the_recipes_target_is_slow_at_every_size_and_keeps_a_slower_learners_own():
    for n_agents in (6, 48):
        carts = {"env": "multi_cartpole", "env_args": {"n_agents": n_agents}}
        assert resolve_train_config(carts).target_update_rate == 0.05
        assert resolve_train_config({**carts, "alg": "lomaq"}).target_update_rate == 0.01
        assert resolve_train_config({**carts, "target_update_rate": 0.5}).target_update_rate == 0.5
        for profile in ("paper", "tuned"):  # the paper's rate, which the tuned profiles kept
            assert resolve_train_config({**carts, "profile": profile}).target_update_rate == 0.5
    assert resolve_train_config({"env": "hallway"}).target_update_rate == 0.05
    continuous = {"env": "multi_cartpole", "env_args": {"actions": "continuous"}}
    assert resolve_train_config(continuous).target_update_rate == 0.05


def test_the_users_settings_beat_every_profile():
    assert resolve_train_config({"env": "hallway", "profile": "tuned"}).epsilon_anneal_steps == 10_000
    assert resolve_train_config({"env": "hallway"}).epsilon_anneal_steps == 30_000
    config = resolve_train_config({"env": "hallway", "batch_size": 12, "epsilon_anneal_steps": 7})
    assert (config.batch_size, config.epsilon_anneal_steps) == (12, 7)
    assert resolve_train_config({"env": "multi_cartpole", "time_input": "none"}).time_input == "none"
    # updates per iteration given alone: the user's loop, not the recipe's replay ratio
    own = resolve_train_config({"env": "hallway", "updates_per_iteration": 4})
    assert (own.updates_per_iteration, own.updates_per_kstep) == (4, 0)


def test_an_unknown_profile_is_refused_by_name():
    with pytest.raises(InvalidInput, match="profile must be one of recipe, tuned, paper, got 'fast'"):
        resolve_train_config({"env": "hallway", "profile": "fast"})


def test_a_config_saved_before_profiles_reads_back_as_the_papers():
    saved = resolve_train_config({"env": "hallway", "profile": "paper"}).to_dict()
    del saved["profile"]
    assert train_config_from_dict(saved, "checkpoint").profile == "paper"
