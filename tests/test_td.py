"""TD(lambda) targets against values worked out by hand."""

import pytest
import torch

from locfacmac.td import td_lambda_targets


def one(rewards, terminated, mask, values, gamma=0.9, lam=0.5):
    t = lambda x: torch.tensor(x, dtype=torch.float32)  # noqa: E731
    return td_lambda_targets(t([rewards]), t([terminated]), t([mask]), t([values]), gamma, lam)[0]


def test_terminating_episode_by_hand():
    # two steps, one block; terminates on step 1
    y = one(rewards=[[1.0], [2.0]], terminated=[0, 1], mask=[1, 1], values=[[0.0], [10.0], [99.0]])
    y1 = 2.0  # terminal: no bootstrap
    y0 = 1.0 + 0.9 * (10.0 + 0.5 * (y1 - 10.0))
    assert y[:, 0].tolist() == pytest.approx([y0, y1])


def test_truncated_episode_bootstraps_fully_and_padding_is_zero():
    # three slots, the episode has two steps and was cut (not terminated) after step 1
    y = one(
        rewards=[[1.0], [2.0], [5.0]],
        terminated=[0, 0, 0],
        mask=[1, 1, 0],
        values=[[0.0], [4.0], [6.0], [8.0]],
    )
    y1 = 2.0 + 0.9 * 6.0  # m_2 = 0: pure bootstrap from Q'_2
    y0 = 1.0 + 0.9 * (4.0 + 0.5 * (y1 - 4.0))
    assert y[:, 0].tolist() == pytest.approx([y0, y1, 0.0])


def test_lambda_zero_is_one_step_and_lambda_one_is_monte_carlo():
    rewards, values = [[1.0], [1.0], [1.0]], [[0.0], [3.0], [3.0], [3.0]]
    y = one(rewards, [0, 0, 1], [1, 1, 1], values, gamma=0.5, lam=0.0)
    assert y[:, 0].tolist() == pytest.approx([1 + 0.5 * 3, 1 + 0.5 * 3, 1.0])
    y = one(rewards, [0, 0, 1], [1, 1, 1], values, gamma=0.5, lam=1.0)
    assert y[:, 0].tolist() == pytest.approx([1 + 0.5 + 0.25, 1 + 0.5, 1.0])


def test_blocks_are_independent():
    torch.manual_seed(0)
    B, T, K = 4, 7, 3
    rewards, values = torch.rand(B, T, K), torch.rand(B, T + 1, K)
    terminated = torch.zeros(B, T)
    mask = torch.ones(B, T)
    both = td_lambda_targets(rewards, terminated, mask, values, 0.99, 0.2)
    for k in range(K):
        alone = td_lambda_targets(
            rewards[..., k : k + 1], terminated, mask, values[..., k : k + 1], 0.99, 0.2
        )
        assert torch.allclose(both[..., k : k + 1], alone)
