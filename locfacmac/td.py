"""TD(lambda) targets over whole episodes (paper Algorithm 1, hyperparameter table: lambda 0.2)."""

from __future__ import annotations

from torch import Tensor


def td_lambda_targets(
    rewards: Tensor,
    terminated: Tensor,
    mask: Tensor,
    target_values: Tensor,
    gamma: float,
    lam: float,
) -> Tensor:
    """Per-block lambda-returns ``y [B, T, K]``, computed backwards over the episode.

    ``rewards [B, T, K]`` are each block's summed local rewards, ``terminated [B, T]``
    marks the step on which the episode terminated, ``mask [B, T]`` the steps that
    belong to the episode, and ``target_values [B, T+1, K]`` the target networks' Q_J at
    every step (index ``t + 1`` is the value after step ``t``).  The recursion is

        y_t = r_t + gamma * (1 - term_t) * (Q'_{t+1} + lam * m_{t+1} * (y_{t+1} - Q'_{t+1}))

    so a terminal step gets no bootstrap, a truncated episode bootstraps fully from
    Q'_{t+1}, and lam = 0 gives one-step targets.  Entries where ``mask`` is 0 are
    zero and must be masked out of any loss.
    """
    B, T, K = rewards.shape
    keep = (1 - terminated.float())[..., None]  # [B, T, 1]
    valid = mask.float()[..., None]  # [B, T, 1]
    targets = rewards.new_zeros(B, T, K)
    later = rewards.new_zeros(B, K)  # y_{t+1}
    later_valid = rewards.new_zeros(B, 1)  # m_{t+1}
    for t in range(T - 1, -1, -1):
        next_value = target_values[:, t + 1]
        blended = next_value + lam * later_valid * (later - next_value)
        later = (rewards[:, t] + gamma * keep[:, t] * blended) * valid[:, t]
        targets[:, t] = later
        later_valid = valid[:, t]
    return targets
