"""Bounded cooperative navigation: confinement and the split coverage reward."""

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from locfacmac.envs import make_env


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 10_000), rows=st.integers(1, 3), cols=st.integers(1, 4), overlap=st.floats(0.0, 0.6)
)
def test_robots_never_leave_their_regions(seed, rows, cols, overlap):
    env = make_env("bcn", num_envs=16, seed=seed, rows=rows, cols=cols, overlap=overlap)
    env.reset()
    gen = torch.Generator().manual_seed(seed)
    for step in range(60):
        # long pushes in one direction drive robots into their walls
        actions = env.random_actions(gen) if step % 20 < 10 else torch.full((16, env.n_agents), step % 5)
        env.step(actions)
        pos = env.physics_state[..., :2]
        assert (pos >= env.low - 1e-6).all() and (pos <= env.high + 1e-6).all()


def test_a_covered_landmark_pays_one_split_among_the_robots_covering_it():
    env = make_env("bcn", rows=1, cols=2, region_size=1.0, overlap=0.4, cover_radius=0.1)
    env.reset()
    # landmark 0 sits in the overlap [0.6, 1.0]; both robots stand on it; landmark 1 is far away
    env.landmarks = torch.tensor([[[0.8, 0.5], [1.5, 0.9]]])
    env.physics_state = torch.tensor([[[0.8, 0.5, 0.0, 0.0], [0.82, 0.5, 0.0, 0.0]]])
    _, _, rewards, *_ = env.step(torch.zeros(1, 2, dtype=torch.long))
    assert rewards[0].tolist() == pytest.approx([0.5, 0.5])
    # robot 1 moves onto its own landmark: each robot now covers one landmark alone
    env.physics_state = torch.tensor([[[0.8, 0.5, 0.0, 0.0], [1.5, 0.9, 0.0, 0.0]]])
    _, _, rewards, *_ = env.step(torch.zeros(1, 2, dtype=torch.long))
    assert rewards[0].tolist() == pytest.approx([1.0, 1.0])
    # nobody near any landmark: nothing is paid
    env.physics_state = torch.tensor([[[0.1, 0.1, 0.0, 0.0], [1.5, 0.1, 0.0, 0.0]]])
    _, _, rewards, *_ = env.step(torch.zeros(1, 2, dtype=torch.long))
    assert rewards.sum() == 0


def test_collision_penalty_is_charged_to_both_robots():
    env = make_env("bcn", rows=1, cols=2, overlap=0.4, collision_penalty=0.25, robot_radius=0.05)
    env.reset()
    env.landmarks = torch.tensor([[[0.1, 0.1], [1.5, 0.1]]])
    env.physics_state = torch.tensor([[[0.8, 0.5, 0.0, 0.0], [0.85, 0.5, 0.0, 0.0]]])
    _, _, rewards, *_ = env.step(torch.zeros(1, 2, dtype=torch.long))
    assert rewards[0].tolist() == pytest.approx([-0.25, -0.25])


def test_region_overlap_graph_of_the_default_layout_is_the_kings_graph():
    env = make_env("bcn")
    assert env.n_agents == 9 and env.episode_limit == 50
    graph = env.true_graph()
    assert graph.number_of_edges() == 20
    assert sorted(graph[4]) == [0, 1, 2, 3, 5, 6, 7, 8]
    assert sorted(graph[0]) == [1, 3, 4]
    assert make_env("bcn", overlap=0.0).true_graph().number_of_edges() == 0


def test_observation_holds_relative_positions_of_neighbours():
    env = make_env("bcn", rows=1, cols=2, overlap=0.4)
    env.reset()
    env.landmarks = torch.tensor([[[0.3, 0.2], [1.2, 0.7]]])
    env.physics_state = torch.tensor([[[0.5, 0.5, 0.1, -0.2], [1.0, 0.25, 0.0, 0.0]]])
    obs = env.observe()[0, 0]
    assert obs[:6].tolist() == pytest.approx([0.0, 0.0, 0.1, -0.2, -0.2, -0.3], abs=1e-6)
    east = obs[6 + 5 : 6 + 10]  # neighbour slot 1 is the cell to the east
    assert east.tolist() == pytest.approx([0.5, -0.25, 0.7, 0.2, 1.0], abs=1e-6)
    assert obs[6:11].tolist() == [0.0] * 5, "no cell to the west"
