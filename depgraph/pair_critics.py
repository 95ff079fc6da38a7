"""All N(N-1) pairwise critics q_i^j in one batched network, and xi from them (paper Algorithm 2).

q_i^j(tau_i, tau_j, a_i, a_j) is agent i's value with agent j's action made explicit: a
table over (a_i, a_j).  Algorithm 2 trains one pair at a time; here every ordered pair
(i, j), i != j, is one group of a grouped MLP, so all of them train from the same replay
batches in one call.  A history tau_i is summarised by agent i's observation and last
action (the inputs of the agents' recurrent nets at that step), or by the observation
alone (``pair_last_action`` off: j's last action is the very a_j being varied one step
earlier, so any spurious dependence of the target critic on that input feeds straight
back into the a_j spread of the target).

Target: agent i's *local* reward plus the discounted target pair critic at the next
step, where i and j take their independent learners' greedy actions g',

    y_ij = r_i + gamma * (1 - term) * q_i^j'(tau_i', tau_j', g_i', g_j'),

an evaluation of the independent learners' greedy policies; or, with the "uniform"
pair policy, the mean of q_i^j' over all (a_i', a_j'), an evaluation of uniformly random
play.  It bootstraps from the pair critic itself (which sees j's observation), not from
i's own value: an action of j often reaches i only after a few steps (a push moves a
cart's neighbour through the spring one step later), which a one-step target valued by
i's own observation misses.

xi_ij = max_{a_i} Var_{a_j} q_i^j(., a_i, a_j), averaged over the valid steps of replay
batches (the arithmetic mean over states).  A scale common to all of xi does not matter,
since thresholds work on log values; scales that differ from row to row do, and
``depgraph.discovery`` can divide each row by its largest entry (``normalise="row"``).

With continuous actions q_i^j cannot be a table: ``ContinuousPairCritics`` reads the
action pair (each over its bound) as inputs and gives one value, and the max and the
variance run over ``samples`` values of a_i and of a_j drawn uniformly per state (a grid
of samples x samples); the "uniform" target's mean over all action pairs becomes the
mean over ``samples`` drawn pairs.  Both kinds answer the same three questions
(``taken``, ``uniform_value``, ``spread``), so discovery trains either the same way.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from locfacmac.networks import GroupedLinear


def ordered_pairs(n_agents: int) -> Tensor:
    """``[P, 2]`` all (i, j) with i != j, row-major (P = N(N-1))."""
    agents = torch.arange(n_agents, device="cpu")
    i, j = torch.meshgrid(agents, agents, indexing="ij")
    keep = i != j
    return torch.stack([i[keep], j[keep]], 1)


class PairCritics(nn.Module):
    """Discrete actions: ``q [P, R, A, A]`` for the pairs ``pairs [P, 2]`` from per-agent inputs ``[R, N, in]``."""

    def __init__(self, pairs: Tensor, input_dim: int, n_actions: int, hidden: int = 64) -> None:
        super().__init__()
        self.register_buffer("pairs", pairs.clone())
        P, A = pairs.shape[0], n_actions
        self.n_actions = A
        self.layers = nn.ModuleList(
            [
                GroupedLinear(P, 2 * input_dim, hidden),
                GroupedLinear(P, hidden, hidden),
                GroupedLinear(P, hidden, A * A),
            ]
        )
        with torch.no_grad():  # start with no dependence on a_j: xi grows only where the data puts it
            self.layers[2].weight.zero_()
            self.layers[2].bias.zero_()

    def forward(self, inputs: Tensor) -> Tensor:
        mine = inputs.index_select(1, self.pairs[:, 0]).transpose(0, 1)  # [P, R, in]
        theirs = inputs.index_select(1, self.pairs[:, 1]).transpose(0, 1)
        x = torch.relu(self.layers[0].grouped(torch.cat([mine, theirs], -1)))
        x = torch.relu(self.layers[1].grouped(x))
        A = self.n_actions
        return self.layers[2].grouped(x).view(x.shape[0], x.shape[1], A, A)  # [P, R, a_i, a_j]

    def taken(self, inputs: Tensor, actions: Tensor) -> Tensor:
        """``[P, R]``: q at the taken actions ``actions [R, N]``."""
        q = self(inputs)
        A = self.n_actions
        a_i = actions.index_select(1, self.pairs[:, 0]).t()  # [P, R]
        a_j = actions.index_select(1, self.pairs[:, 1]).t()
        return q.reshape(*q.shape[:2], A * A).gather(-1, (a_i * A + a_j)[..., None]).squeeze(-1)

    def uniform_value(self, inputs: Tensor, generator: torch.Generator | None = None) -> Tensor:
        """``[P, R]``: the mean of q over every action pair (the value of uniform play)."""
        return self(inputs).mean((-2, -1))

    def spread(self, inputs: Tensor, generator: torch.Generator | None = None) -> Tensor:
        """``[P, R]``: each pair's influence at each row."""
        return influence(self(inputs))


class ContinuousPairCritics(nn.Module):
    """q_i^j(tau_i, tau_j, a_i, a_j) on continuous actions: the actions (over ``bound``) are
    inputs, one value comes out; maxima, variances and means over actions are taken over
    ``samples`` uniform draws per state (see the module docstring)."""

    def __init__(
        self, pairs: Tensor, input_dim: int, action_dim: int, bound: float, samples: int, hidden: int = 64
    ) -> None:
        super().__init__()
        self.register_buffer("pairs", pairs.clone())
        P = pairs.shape[0]
        self.action_dim, self.bound, self.samples = action_dim, bound, samples
        self.layers = nn.ModuleList(
            [
                GroupedLinear(P, 2 * input_dim + 2 * action_dim, hidden),
                GroupedLinear(P, hidden, hidden),
                GroupedLinear(P, hidden, 1),
            ]
        )
        with torch.no_grad():  # as the table critics: no dependence on a_j at the start
            self.layers[2].weight.zero_()
            self.layers[2].bias.zero_()

    def values(self, inputs: Tensor, a_i: Tensor, a_j: Tensor) -> Tensor:
        """``[P, R, S]``: q at ``S`` action pairs per row, ``a_i, a_j [P, R, S, D]`` in [-1, 1]."""
        P, R, S, _ = a_i.shape
        mine = inputs.index_select(1, self.pairs[:, 0]).transpose(0, 1)  # [P, R, in]
        theirs = inputs.index_select(1, self.pairs[:, 1]).transpose(0, 1)
        # the first layer's histories part once per row, its actions part once per sample
        first = self.layers[0]
        split = first.weight.shape[1] - 2 * self.action_dim
        seen = torch.baddbmm(first.bias[:, None], torch.cat([mine, theirs], -1), first.weight[:, :split])
        acted = torch.bmm(torch.cat([a_i, a_j], -1).reshape(P, R * S, -1), first.weight[:, split:])
        x = torch.relu(acted.view(P, R, S, -1) + seen[:, :, None]).view(P, R * S, -1)
        x = torch.relu(self.layers[1].grouped(x))
        return self.layers[2].grouped(x).view(P, R, S)

    def _draws(
        self, shape: tuple[int, ...], generator: torch.Generator | None, device: torch.device
    ) -> Tensor:
        cpu = generator.device if generator is not None else "cpu"
        u = torch.rand(*shape, self.action_dim, generator=generator, device=cpu)
        return (2 * u - 1).to(device)  # drawn on the CPU: one stream, whatever the device

    def taken(self, inputs: Tensor, actions: Tensor) -> Tensor:
        """``[P, R]``: q at the taken actions ``actions [R, N, D]`` (in the env's bounds)."""
        scaled = (actions / self.bound).clamp(-1.0, 1.0)
        a_i = scaled.index_select(1, self.pairs[:, 0]).transpose(0, 1)[:, :, None]  # [P, R, 1, D]
        a_j = scaled.index_select(1, self.pairs[:, 1]).transpose(0, 1)[:, :, None]
        return self.values(inputs, a_i, a_j).squeeze(-1)

    def uniform_value(self, inputs: Tensor, generator: torch.Generator | None = None) -> Tensor:
        """``[P, R]``: the mean of q over ``samples`` uniformly drawn action pairs."""
        shape = (self.pairs.shape[0], inputs.shape[0], self.samples)
        a_i, a_j = self._draws(shape, generator, inputs.device), self._draws(shape, generator, inputs.device)
        return self.values(inputs, a_i, a_j).mean(-1)

    def spread(self, inputs: Tensor, generator: torch.Generator | None = None) -> Tensor:
        """``[P, R]``: max over ``samples`` drawn a_i of the variance over ``samples`` drawn a_j."""
        P, R, K = self.pairs.shape[0], inputs.shape[0], self.samples
        a_i = self._draws((P, R, K), generator, inputs.device)[:, :, :, None].expand(P, R, K, K, -1)
        a_j = self._draws((P, R, K), generator, inputs.device)[:, :, None].expand(P, R, K, K, -1)
        q = self.values(inputs, a_i.reshape(P, R, K * K, -1), a_j.reshape(P, R, K * K, -1))
        return influence(q.view(P, R, K, K))


def pair_td_loss(chosen: Tensor, targets: Tensor, weights: Tensor | None = None) -> Tensor:
    """Mean over pairs and rows of ``(y_ij - q_i^j(a_i, a_j))^2``: ``chosen, targets [P, R]``;
    with ``weights [P, R]`` each pair's mean is over its weighted rows (placebo critics
    count only some), so every pair's gradient keeps the same scale."""
    squared = (chosen - targets.detach()) ** 2
    if weights is None:
        return squared.mean()
    return ((squared * weights).sum(1) / weights.sum(1).clamp(min=1)).mean()


def influence(q: Tensor) -> Tensor:
    """``max_{a_i} Var_{a_j} q`` per pair and row: ``[P, R, A, A] -> [P, R]`` (population variance)."""
    return q.var(-1, unbiased=False).amax(-1)
