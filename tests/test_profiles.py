"""The two profiles of training defaults: ``tuned`` (the default) and ``paper`` (the paper's table)."""

import pytest

from groundwork.errors import InvalidInput
from locfacmac.train_config import TUNED_DEFAULTS, resolve_train_config, train_config_from_dict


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
def test_the_tuned_profile_is_the_default_with_the_learners_and_envs_own_choices(alg, monotonic):
    tuned = resolve_train_config({"env": "hallway", "alg": alg})
    assert tuned.profile == "tuned"
    for key, value in TUNED_DEFAULTS.items():
        assert getattr(tuned, key) == value, key
    assert tuned.monotonic_mixer is monotonic
    assert (tuned.critic_lr, tuned.agent_net) == (0.0005, "gru"), "the env's paper column stays beneath"
    robots = resolve_train_config({"env": "bcn", "alg": alg})
    assert (robots.agent_net, robots.chunk_len, robots.batch_size, robots.updates_per_iteration) == (
        "mlp",
        10,
        64,
        16,
    )
    assert robots.monotonic_mixer and robots.critic_lr == 0.003 and robots.kappa == 1
    cartpole = resolve_train_config({"env": "multi_cartpole", "alg": alg})
    assert (cartpole.agent_net, cartpole.chunk_len, cartpole.batch_size, cartpole.time_input) == (
        "mlp",
        16,
        64,
        "none",
    )
    assert cartpole.monotonic_mixer and cartpole.critic_lr == 0.008
    if alg == "locfacmac":  # continuous forces: the same tuning
        forces = resolve_train_config(
            {"env": "multi_cartpole", "env_args": {"actions": "continuous"}, "alg": alg}
        )
        assert (forces.batch_size, forces.updates_per_iteration, forces.chunk_len) == (64, 32, 16)
        # the deterministic learner's own choice, where the env makes none
        assert resolve_train_config(
            {"env": "bcn", "env_args": {"actions": "continuous"}, "alg": alg}
        ).monotonic_mixer
        paper = resolve_train_config(
            {"env": "multi_cartpole", "env_args": {"actions": "continuous"}, "alg": alg, "profile": "paper"}
        )
        assert (paper.batch_size, paper.updates_per_iteration) == (128, 1)


def test_the_users_settings_beat_both_profiles_and_env_tuning():
    assert resolve_train_config({"env": "hallway"}).epsilon_anneal_steps == 10_000
    config = resolve_train_config({"env": "hallway", "batch_size": 12, "epsilon_anneal_steps": 7})
    assert (config.batch_size, config.epsilon_anneal_steps) == (12, 7)
    assert resolve_train_config({"env": "multi_cartpole", "time_input": "fraction"}).time_input == "fraction"


def test_an_unknown_profile_is_refused_by_name():
    with pytest.raises(InvalidInput, match="profile must be one of tuned, paper, got 'fast'"):
        resolve_train_config({"env": "hallway", "profile": "fast"})


def test_a_config_saved_before_profiles_reads_back_as_the_papers():
    saved = resolve_train_config({"env": "hallway", "profile": "paper"}).to_dict()
    del saved["profile"]
    assert train_config_from_dict(saved, "checkpoint").profile == "paper"
