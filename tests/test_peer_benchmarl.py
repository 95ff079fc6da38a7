"""The side-by-side benchmark's reading of our runs: BenchMARL's task settings on our
command line, and returns per agent on BenchMARL's scale (a shared reward is every agent's)."""

import re
from pathlib import Path

import pytest

from benchmarks.peer_benchmarl import TASKS, Run, benchmarl_command, locfac_command, locfac_points


def test_our_command_carries_benchmarl_task_settings():
    command = locfac_command("vmas/balance", "continuous", 3, Path("run"), ["--alg", "facmac"])
    pairs = {command[k + 1] for k, word in enumerate(command) if word == "--env-arg"}
    assert {"n_agents=4", "max_steps=100", "package_mass=5", 'rewards="shared"'} <= pairs
    assert 'actions="continuous"' in pairs
    assert command[command.index("--env") + 1] == "vmas/balance"
    assert command[command.index("--seed") + 1] == "3" and command[-2:] == ["--alg", "facmac"]


def test_returns_per_agent_split_local_rewards_and_keep_a_shared_one_whole(tmp_path):
    (tmp_path / "metrics.csv").write_text("t_env,wall_s,test_return_mean\n10,1.5,\n12000,30.0,6.0\n")
    assert locfac_points(tmp_path, TASKS["vmas/navigation"]) == [(12000, 30.0, 2.0)]
    assert locfac_points(tmp_path, TASKS["vmas/balance"]) == [(12000, 30.0, 6.0)]


def test_a_benchmarl_run_takes_the_actions_it_is_given():
    assert Run.parse("benchmarl:mappo", 0).actions == "continuous"
    assert Run.parse("benchmarl:qmix", 0).actions == "discrete"
    discrete = Run.parse("benchmarl:mappo:discrete", 1)
    command = benchmarl_command("py", discrete.what, discrete.actions, "vmas/navigation", 1, Path("o"))
    assert "experiment.prefer_continuous_actions=false" in command and "algorithm=mappo" in command
    default = benchmarl_command("py", "mappo", "continuous", "vmas/navigation", 1, Path("o"))
    assert not any(word.startswith("experiment.prefer_continuous_actions") for word in default)


@pytest.mark.parametrize(
    "kind, message",
    [("benchmarl", "benchmarl:ALG[:ACTIONS]"), ("locfac:fast", "continuous or discrete"),
     ("benchmarl:mappo:joint", "continuous or discrete"), ("peer:mappo", "benchmarl:ALG[:ACTIONS]")],
)  # fmt: skip
def test_a_run_that_names_no_side_or_actions_is_refused(kind, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        Run.parse(kind, 0)
