"""Coupled cart-poles: one step against the equations and spring forces written out by hand."""

import math

import pytest
import torch

from locfacmac.envs import make_env

G, MC, MP, L, F, DT = 9.8, 1.0, 0.1, 0.5, 10.0, 0.02


def hand_step(x, x_dot, theta, theta_dot, force):
    """Gymnasium's CartPole Euler step, written independently of the package."""
    total = MC + MP
    temp = (force + MP * L * theta_dot**2 * math.sin(theta)) / total
    theta_acc = (G * math.sin(theta) - math.cos(theta) * temp) / (
        L * (4 / 3 - MP * math.cos(theta) ** 2 / total)
    )
    x_acc = temp - MP * L * theta_acc * math.cos(theta) / total
    return [x + DT * x_dot, x_dot + DT * x_acc, theta + DT * theta_dot, theta_dot + DT * theta_acc]


def test_one_step_equals_cartpole_equations_with_hand_computed_springs():
    k, sp = 7.0, 1.5
    env = make_env("multi_cartpole", n_agents=3, spring_k=k, spacing=sp)
    env.reset()
    state = [[0.2, 0.1, 0.05, -0.3], [1.3, -0.2, -0.02, 0.1], [3.1, 0.0, 0.01, 0.2]]
    env.physics_state = torch.tensor([state])
    actions = [1, 0, 1]
    _, _, rewards, terminated, _, _ = env.step(torch.tensor([actions]))
    x = [s[0] for s in state]
    # springs: wall(-1.5) ~ cart0 ~ cart1 ~ cart2 ~ wall(4.5), rest length 1.5
    springs = [
        k * ((x[1] - x[0]) - sp) - k * ((x[0] - (-sp)) - sp),
        k * ((x[2] - x[1]) - sp) - k * ((x[1] - x[0]) - sp),
        k * ((3 * sp - x[2]) - sp) - k * ((x[2] - x[1]) - sp),
    ]
    for i in range(3):
        push = F if actions[i] == 1 else -F
        expected = hand_step(*state[i], push + springs[i])
        assert env.physics_state[0, i].tolist() == pytest.approx(expected, rel=1e-5, abs=1e-6)
    assert rewards[0].tolist() == [1.0, 1.0, 1.0]
    assert not terminated[0]


def test_springs_use_positions_before_the_step_symmetrically():
    # mirror-image states must give mirror-image results (no left-to-right sweep)
    env = make_env("multi_cartpole", n_agents=2, spacing=1.0, num_envs=2)
    env.reset()
    env.physics_state = torch.tensor(
        [[[0.3, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0, 0.0], [0.7, 0.0, 0.0, 0.0]]]
    )
    env.step(torch.tensor([[1, 0], [1, 0]]))
    a, b = env.physics_state[0], env.physics_state[1]
    assert float(a[0, 1]) == pytest.approx(-float(b[1, 1]), abs=1e-6)
    assert float(a[1, 1]) == pytest.approx(-float(b[0, 1]), abs=1e-6)


def test_failed_carts_stop_moving_and_stop_scoring():
    env = make_env("multi_cartpole", n_agents=3)
    env.reset()
    state = [[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.2, 1.0], [2.0, 0.0, 0.0, 0.0]]  # cart 1 tips over
    env.physics_state = torch.tensor([state])
    _, _, rewards, terminated, _, _ = env.step(torch.tensor([[1, 1, 1]]))
    assert rewards[0].tolist() == [1.0, 0.0, 1.0]
    frozen = env.physics_state[0, 1].clone()
    assert frozen[1] == 0 and frozen[3] == 0, "a failed cart's velocities are zeroed"
    for _ in range(5):
        _, _, rewards, terminated, _, _ = env.step(torch.tensor([[0, 1, 0]]))
        assert rewards[0, 1] == 0
    assert torch.equal(env.physics_state[0, 1], frozen)
    assert not terminated[0]


def test_cart_leaving_the_track_fails_and_all_failed_terminates():
    env = make_env("multi_cartpole", n_agents=1, spacing=1.0, spring_k=0.0)
    env.reset()
    env.physics_state = torch.tensor([[[0.99, 5.0, 0.0, 0.0]]])  # about to pass the wall at 1.0
    _, _, rewards, terminated, truncated, _ = env.step(torch.tensor([[1]]))
    assert rewards[0, 0] == 0 and terminated[0] and not truncated[0]


def test_observation_is_displacement_from_rest():
    env = make_env("multi_cartpole", n_agents=4, spacing=2.0, num_envs=64, seed=1)
    obs, state = env.reset()
    assert obs[..., 0].abs().max() <= 0.05 + 1e-6
    assert torch.equal(obs.reshape(64, -1), state)
    assert env.physics_state[:, :, 0].mean(0).tolist() == pytest.approx([0, 2, 4, 6], abs=0.02)


def test_without_springs_no_cart_affects_another_so_the_true_graph_has_no_edges():
    graph = make_env("multi_cartpole", n_agents=4, spring_k=0.0).true_graph()
    assert sorted(graph.nodes) == [0, 1, 2, 3] and graph.number_of_edges() == 0
    assert sorted(make_env("multi_cartpole", n_agents=4).true_graph().edges) == [(0, 1), (1, 2), (2, 3)]
