"""Hallway rules checked on hand-made positions (ARCHITECTURE.md, "The environment contract"; paper Section V-A-1)."""

import pytest
import torch

from groundwork.errors import InvalidInput
from locfacmac.envs import make_env
from locfacmac.envs.reference import reference_return

STAY, TOWARDS, AWAY = 0, 1, 2


def hallway(groups, chain_length=4, episode_limit=300, num_envs=1, **kw):
    env = make_env(
        "hallway",
        num_envs=num_envs,
        seed=0,
        groups=groups,
        chain_length=chain_length,
        episode_limit=episode_limit,
        **kw,
    )
    env.reset()
    return env


def act(*actions):
    return torch.tensor([actions], dtype=torch.long)


def test_group_arriving_together_scores_one_split_equally():
    env = hallway([[0, 1, 2], [3, 4]])
    env.physics_state = torch.tensor([[1, 1, 1, 3, 3]])
    _, _, rewards, terminated, truncated, _ = env.step(act(TOWARDS, TOWARDS, TOWARDS, STAY, STAY))
    assert rewards[0].tolist() == pytest.approx([1 / 3, 1 / 3, 1 / 3, 0, 0])
    assert rewards.sum() == pytest.approx(1.0)
    assert not terminated[0] and not truncated[0]
    # the scored group is inactive now: its members stay put whatever they do
    env.step(act(AWAY, AWAY, AWAY, STAY, STAY))
    assert env.physics_state[0, :3].tolist() == [0, 0, 0]


def test_early_arrival_disqualifies_the_group_for_the_episode():
    env = hallway([[0, 1], [2, 3]])
    env.physics_state = torch.tensor([[1, 2, 3, 3]])
    _, _, rewards, *_ = env.step(act(TOWARDS, TOWARDS, STAY, STAY))  # agent 0 arrives alone
    assert rewards.sum() == 0
    assert env.physics_state[0].tolist() == [0, 1, 3, 3]
    # agent 1 reaching the goal later earns nothing: the group is out
    _, _, rewards, *_ = env.step(act(STAY, TOWARDS, STAY, STAY))
    assert rewards.sum() == 0
    assert env.physics_state[0].tolist() == [0, 1, 3, 3], "a disqualified group no longer moves"
    obs = env.observe()
    assert obs[0, :2, -1].tolist() == [0.0, 0.0] and obs[0, 2:, -1].tolist() == [1.0, 1.0]


def test_two_groups_scoring_on_the_same_step_are_held_back():
    env = hallway([[0, 1], [2, 3], [4]])
    env.physics_state = torch.tensor([[1, 1, 1, 1, 2]])
    _, _, rewards, terminated, *_ = env.step(act(TOWARDS, TOWARDS, TOWARDS, TOWARDS, TOWARDS))
    assert rewards.sum() == 0
    assert env.physics_state[0].tolist() == [1, 1, 1, 1, 1], "held groups stay where they were"
    assert not terminated[0]
    assert env.last_held[0].tolist() == [True, True, False]
    # one group alone may then score
    _, _, rewards, *_ = env.step(act(TOWARDS, TOWARDS, STAY, STAY, STAY))
    assert rewards[0].tolist() == pytest.approx([0.5, 0.5, 0, 0, 0])
    assert not env.last_held.any()


def test_without_the_hold_back_rule_groups_arriving_together_all_score():
    env = hallway([[0, 1], [2, 3], [4]], hold_back=False)
    env.physics_state = torch.tensor([[1, 1, 1, 1, 2]])
    _, _, rewards, *_ = env.step(act(TOWARDS, TOWARDS, TOWARDS, TOWARDS, TOWARDS))
    assert rewards[0].tolist() == pytest.approx([0.5, 0.5, 0.5, 0.5, 0])
    assert not env.last_held.any()


def test_one_agent_groups_without_the_hold_back_rule_have_an_empty_true_graph():
    env = make_env("hallway", groups=[[0], [1], [2], [3]], hold_back=False)
    assert env.true_graph().number_of_nodes() == 4 and env.true_graph().number_of_edges() == 0


def test_episode_terminates_when_every_group_has_scored_or_failed():
    env = hallway([[0, 1], [2]])
    env.physics_state = torch.tensor([[1, 2, 1]])
    _, _, rewards, terminated, *_ = env.step(act(TOWARDS, TOWARDS, STAY))  # group 0 fails
    assert not terminated[0]
    _, _, rewards, terminated, truncated, _ = env.step(act(STAY, STAY, TOWARDS))  # group 1 scores
    assert rewards[0].tolist() == [0, 0, 1]
    assert terminated[0] and not truncated[0]


def test_episode_is_truncated_at_the_limit():
    env = hallway([[0, 1]], episode_limit=3)
    env.physics_state = torch.tensor([[2, 2]])
    flags = [env.step(act(STAY, STAY))[3:5] for _ in range(3)]
    assert [bool(tr[0]) for _, tr in flags] == [False, False, True]
    assert not any(bool(te[0]) for te, _ in flags)


def test_moves_are_clamped_to_the_chain_and_starts_lie_in_one_to_length():
    env = make_env("hallway", num_envs=500, seed=3, chain_length=[1, 2, 3, 4], groups=[[0, 1], [2, 3]])
    env.reset()
    start = env.physics_state
    assert start.min() >= 1
    assert (start <= torch.tensor([1, 2, 3, 4])).all()
    assert (start[:, 3] == 4).any() and (start[:, 3] == 1).any()
    env.physics_state = torch.tensor([[1, 2, 3, 4]] * 500)
    env.step(torch.full((500, 4), AWAY))
    assert env.physics_state[0].tolist() == [1, 2, 3, 4]


def test_defaults_are_the_papers_twelve_agents_in_five_groups():
    env = make_env("hallway")
    assert env.n_agents == 12 and env.episode_limit == 300
    assert env.reward_groups == ((0, 1), (2, 3), (4, 5), (6, 7, 8), (9, 10, 11))
    edges = {tuple(sorted(e)) for e in env.true_graph().edges()}
    assert edges == {(0, 1), (2, 3), (4, 5), (6, 7), (6, 8), (7, 8), (9, 10), (9, 11), (10, 11)}


def test_forty_eight_agents_are_the_papers_layout_four_times_and_the_reference_scores_every_group():
    env = make_env("hallway", n_agents=48)
    assert len(env.reward_groups) == 20
    assert env.reward_groups[5:10] == ((12, 13), (14, 15), (16, 17), (18, 19, 20), (21, 22, 23))
    edges = {tuple(sorted(e)) for e in env.true_graph().edges()}
    assert len(edges) == 36 and (45, 47) in edges and (11, 12) not in edges
    reference = reference_return("hallway", {"n_agents": 48}, episodes=16)
    assert reference.mean == pytest.approx(20.0)  # 20 groups, each arriving alone
    assert make_env("hallway", n_agents=24).reward_groups[5] == (12, 13)
    assert make_env("hallway", n_agents=8).reward_groups == ((0, 1), (2, 3), (4, 5), (6, 7))


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"groups": [[0, 1], [1, 2]]}, "groups overlap: agents [1]"),
        ({"groups": [[0, 1], [3]], "n_agents": 4}, "groups miss agents [2]"),
        ({"groups": [[0, 7]], "n_agents": 2}, "outside 0..1"),
        ({"groups": [[0], []]}, "empty group"),
        ({"chain_length": 0}, "chain_length must be a positive integer"),
        ({"chain_length": [2, 2]}, "one per agent"),
        ({"episode_limit": -5}, "episode_limit must be a positive integer"),
        ({"hold_back": "no"}, "hold_back must be true or false, got 'no'"),
        ({"colour": "red"}, "unknown setting 'colour'"),
    ],
)
def test_invalid_overrides_raise_one_clear_error_naming_the_key(overrides, message):
    with pytest.raises(InvalidInput, match=None) as error:
        make_env("hallway", **overrides)
    assert message in str(error.value)
