"""Continuous actions on the built-in envs: bounds, dynamics, references, rollout discovery."""

import math

import pytest
import torch

from depgraph.discover_config import discover_config
from depgraph.discovery import discover
from depgraph.graph import recovery
from depgraph.pair_critics import ContinuousPairCritics, ordered_pairs, pair_td_loss
from depgraph.report import discovered_graph
from groundwork.errors import InvalidInput
from locfacmac.envs import make_env
from locfacmac.envs.bcn import DT
from locfacmac.envs.reference import reference_return
from locfacmac.envs.rollout import run_policy

CONTINUOUS = {"actions": "continuous"}


def test_the_action_spaces_say_what_they_take():
    cart = make_env("multi_cartpole", num_envs=4, seed=0, **CONTINUOUS)
    robots = make_env("bcn", num_envs=4, seed=0, **CONTINUOUS)
    assert (cart.action_dim, cart.action_bound, cart.n_actions) == (1, 1.0, 0)
    assert (robots.action_dim, robots.action_bound) == (2, robots.config.max_speed)
    assert robots.action_text() == "continuous, 2 per agent in [-1, 1]"
    assert make_env("bcn").action_text() == "5 discrete"
    drawn = robots.random_actions()
    assert drawn.shape == (4, 9, 2) and drawn.dtype == torch.float32
    assert float(drawn.abs().max()) <= robots.action_bound


def test_wrong_and_non_finite_actions_are_refused():
    env = make_env("bcn", num_envs=2, seed=0, **CONTINUOUS)
    env.reset()
    with pytest.raises(InvalidInput, match=r"continuous actions must be a float tensor of shape \[2, 9, 2\]"):
        env.step(torch.zeros(2, 9, dtype=torch.long))
    bad = torch.zeros(2, 9, 2)
    bad[1, 3, 0] = math.nan
    with pytest.raises(InvalidInput, match="actions must be finite numbers"):
        env.step(bad)


def test_a_full_push_is_the_discrete_push_and_larger_values_are_clipped():
    discrete = make_env("multi_cartpole", num_envs=3, seed=5, n_agents=4)
    continuous = make_env("multi_cartpole", num_envs=3, seed=5, n_agents=4, **CONTINUOUS)
    a, b = discrete.reset()[0], continuous.reset()[0]
    assert torch.equal(a, b)
    g = torch.Generator().manual_seed(1)
    for _ in range(40):
        pushes = torch.randint(0, 2, (3, 4), generator=g)
        force = (2.0 * pushes - 1) * 3.0  # beyond the bound: clipped to +-1
        a = discrete.step(pushes)
        b = continuous.step(force[..., None])
        for x, y in zip(a[:5], b[:5]):
            assert torch.equal(x, y)


def test_a_velocity_command_becomes_the_velocity_scaled_to_the_maximum_speed():
    env = make_env("bcn", num_envs=1, seed=0, **CONTINUOUS)
    env.reset()
    robots = env.physics_state  # a live view
    robots[0, :, :2] = (env.low + env.high) / 2  # every robot at its region's centre, at rest
    robots[0, :, 2:] = 0.0
    start = robots[0, :, :2].clone()
    command = torch.zeros(1, 9, 2)
    command[0, 4] = torch.tensor([0.3, -0.4])  # speed 0.5: kept
    command[0, 0] = torch.tensor([1.0, 1.0])  # speed sqrt 2: scaled to 1
    command[0, 8] = torch.tensor([-7.0, 0.0])  # beyond the bound: clipped to -1
    env.step(command)
    after = env.physics_state[0]
    expected = torch.zeros(9, 2)
    expected[4] = torch.tensor([0.3, -0.4])
    expected[0] = torch.tensor([1.0, 1.0]) / math.sqrt(2)
    expected[8] = torch.tensor([-1.0, 0.0])
    assert torch.allclose(after[:, 2:], expected, atol=1e-6)
    assert torch.allclose(after[:, :2], start + expected * DT, atol=1e-6)


def test_the_continuous_references_beat_random_play():
    cart = reference_return("multi_cartpole", {"n_agents": 4, **CONTINUOUS}, episodes=16)
    assert cart.mean == pytest.approx(4 * 300)  # every pole up for the whole episode
    robots = reference_return("bcn", CONTINUOUS, episodes=32)
    random_play = run_policy(make_env("bcn", num_envs=32, seed=0, **CONTINUOUS), 200).mean_return
    assert robots.mean > 5 * random_play


def test_rollout_discovery_with_sampled_actions_recovers_the_four_cart_line():
    config = discover_config(
        {"env": "multi_cartpole", "env_args": {"n_agents": 4, **CONTINUOUS}, "mode": "rollout", "seed": 0}
    )
    found = discover(config, show_progress=False)
    xi, graph, _ = discovered_graph(found.xi, config)
    assert sorted(graph.edges()) == [(0, 1), (1, 2), (2, 3)]
    truth = make_env("multi_cartpole", n_agents=4).true_graph()
    assert recovery(xi, graph, truth)["f1"] == 1.0
    again = discover(config, show_progress=False)
    assert (again.raw == found.raw).all()  # the seed decides the sampled actions


def test_the_pettingzoo_view_of_a_continuous_env_has_box_actions():
    pytest.importorskip("pettingzoo")
    from pettingzoo.test import parallel_api_test

    from locfacmac.envs.pettingzoo_adapter import PettingZooEnv

    env = PettingZooEnv("multi_cartpole", n_agents=3, **CONTINUOUS)
    space = env.action_space("agent_0")
    assert (space.shape, float(space.low[0]), float(space.high[0])) == ((1,), -1.0, 1.0)
    parallel_api_test(env, num_cycles=20)


def test_continuous_pair_critics_find_the_one_pair_whose_actions_interact():
    # agent 0's value depends on a_1 (a_0 * a_1); every other value only on the agent's own
    # action: xi must single out (0, 1) after a plain regression on uniform actions
    torch.manual_seed(0)
    pairs = ordered_pairs(3)
    critics = ContinuousPairCritics(pairs, input_dim=2, action_dim=1, bound=2.0, samples=5, hidden=32)
    optimiser = torch.optim.Adam(critics.parameters(), lr=0.01)
    generator = torch.Generator().manual_seed(1)
    for _ in range(300):
        inputs, actions = torch.randn(256, 3, 2), torch.rand(256, 3, 1) * 4 - 2
        a = (actions / 2).squeeze(-1)  # in [-1, 1]
        own = a.index_select(1, pairs[:, 0]).t()  # [P, R]
        coupled = ((pairs[:, 0] == 0) & (pairs[:, 1] == 1))[:, None]
        targets = torch.where(coupled, a[:, 0] * a[:, 1], own)
        loss = pair_td_loss(critics.taken(inputs, actions), targets)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    xi = critics.spread(torch.randn(512, 3, 2), generator).mean(1)
    strongest = int(xi.argmax())
    assert pairs[strongest].tolist() == [0, 1]
    assert xi[strongest] > 10 * xi[torch.arange(len(pairs)) != strongest].max(), xi
    # the mean over sampled pairs values uniform play: E[a_0 a_1] = 0, E[a_i] = 0
    assert critics.uniform_value(torch.randn(512, 3, 2), generator).mean(1).abs().max() < 0.1


def test_critic_mode_discovery_runs_on_continuous_actions_with_uniform_play():
    config = discover_config(
        {"env": "multi_cartpole", "env_args": {"n_agents": 3, "actions": "continuous"}, "steps": 3000}
    )
    assert (config.pair_policy, config.epsilon_finish) == ("uniform", 1.0)  # the continuous defaults
    found = discover(config, show_progress=False)
    assert found.xi.shape == (3, 3) and (found.xi >= 0).all() and found.xi.trace() == 0
    assert found.xi.max() > 0
