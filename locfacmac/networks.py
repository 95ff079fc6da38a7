"""Per-agent networks evaluated for all agents in one call (paper Section V-B).

No parameter sharing is the paper's setting, so every agent (or block) owns its
weights; they are stored stacked along a group axis and applied with one einsum
instead of a Python loop over agents.  ``groups=1`` shares one set of weights.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn


def grouped_product(x: Tensor, weight: Tensor, bias: Tensor) -> Tensor:
    """``x [G, M, in] @ weight [G', in, out] + bias [G', out]`` per group, where G' is G or
    1 (weights shared by every group: one product over all G * M rows)."""
    if weight.shape[0] == 1 and x.shape[0] != 1:
        G, M = x.shape[:2]
        return grouped_product(x.reshape(1, G * M, x.shape[-1]), weight, bias).view(G, M, -1)
    return torch.baddbmm(bias[:, None], x, weight)


class GroupedLinear(nn.Module):
    """``G`` independent linear layers applied at once: ``[..., G, in] -> [..., G, out]``.

    With ``groups=1`` the single layer is broadcast over whatever group axis the input has.
    Each group is initialised like ``nn.Linear`` (uniform in +-1/sqrt(in)).
    """

    def __init__(self, groups: int, in_features: int, out_features: int) -> None:
        super().__init__()
        bound = 1 / math.sqrt(in_features)
        # initialised on the CPU whatever torch's default device: a seed gives the same weights
        # on any device, and the learner moves the module to its own afterwards
        cpu = torch.device("cpu")
        self.weight = nn.Parameter(
            torch.empty(groups, in_features, out_features, device=cpu).uniform_(-bound, bound)
        )
        self.bias = nn.Parameter(torch.empty(groups, out_features, device=cpu).uniform_(-bound, bound))

    def forward(self, x: Tensor) -> Tensor:
        return torch.einsum("...gi,gio->...go", x, self.weight) + self.bias

    def grouped(self, x: Tensor) -> Tensor:
        """The same map on group-major input ``[G, M, in] -> [G, M, out]``: one ``baddbmm``,
        with no permutes, which is what long unrolls and their backward passes want."""
        return grouped_product(x, self.weight, self.bias)

    def grouped_ids(self, x: Tensor, id_at: int | None) -> Tensor:
        """:meth:`grouped` on agent-major input ``[N, M, in - N]`` that leaves out the agents'
        one-hot ids: the weight's rows ``id_at .. id_at + N`` are the ids', and agent n's row
        is added rather than multiplied by a one-hot, the same map at a cost per row that
        does not grow with N (a one-hot id costs N per row, N^2 per step of the team)."""
        if id_at is None:
            return self.grouped(x)
        N, W = x.shape[0], self.weight
        rest = torch.cat([W[:, :id_at], W[:, id_at + N :]], 1)
        ids = W[:, id_at : id_at + N]  # [G, N, out]
        agents = torch.arange(N, device=W.device)
        own = ids[0] if W.shape[0] == 1 else ids[agents, agents]  # [N, out]: agent n's id row
        return grouped_product(x, rest, self.bias) + own[:, None]

    def shared_input(self, x: Tensor) -> Tensor:
        """All ``G`` maps of one input ``x [R, in] -> [G, R, out]``, as one matrix product
        (the block mixers' hypernetworks all read the same global state)."""
        G, i, o = self.weight.shape
        out = torch.addmm(self.bias.reshape(1, G * o), x, self.weight.transpose(0, 1).reshape(i, G * o))
        return out.view(-1, G, o).transpose(0, 1)  # [G, R, out]


class GroupedGRUCell(nn.Module):
    """A GRU cell per group (the gate equations of ``torch.nn.GRUCell``): ``[..., G, *]``."""

    def __init__(self, groups: int, in_features: int, hidden: int) -> None:
        super().__init__()
        self.hidden = hidden
        self.input_map = GroupedLinear(groups, in_features, 3 * hidden)
        self.hidden_map = GroupedLinear(groups, hidden, 3 * hidden)

    def forward(self, x: Tensor, h: Tensor) -> Tensor:
        return self.step_gates(self.input_map(x), self.hidden_map(h), h)

    @staticmethod
    def step_gates(gi: Tensor, gh: Tensor, h: Tensor) -> Tensor:
        """The gate equations from the input gates ``gi`` and hidden gates ``gh``; a sequence's
        input gates can then be computed for all time steps in one call."""
        H = h.shape[-1]
        # reset and update gates in one sigmoid; h' = n + z * (h - n) is (1 - z) * n + z * h
        reset, update = torch.sigmoid(gi[..., : 2 * H] + gh[..., : 2 * H]).chunk(2, -1)
        candidate = torch.tanh(torch.addcmul(gi[..., 2 * H :], reset, gh[..., 2 * H :]))
        return torch.addcmul(candidate, update, h - candidate)


class RecurrentAgents(nn.Module):
    """Linear -> ReLU -> GRU(hidden) -> Linear for every agent: the actor of the paper,
    and the per-agent Q-network of the value learner.

    Input per agent: own observation, own last action (one-hot) and, optionally, a
    one-hot agent id; output ``[..., N, n_actions]`` (logits or Q-values).  With ``id_at``
    the inputs leave the ids out and the first layer adds each agent's id row
    (:meth:`GroupedLinear.grouped_ids`); ``input_dim`` still counts them.
    """

    def __init__(
        self,
        n_agents: int,
        input_dim: int,
        n_actions: int,
        hidden: int = 64,
        share: bool = False,
        id_at: int | None = None,
    ) -> None:
        super().__init__()
        groups = 1 if share else n_agents
        self.n_agents, self.hidden, self.id_at = n_agents, hidden, id_at
        self.encode = GroupedLinear(groups, input_dim, hidden)
        self.cell = GroupedGRUCell(groups, hidden, hidden)
        self.head = GroupedLinear(groups, hidden, n_actions)

    def initial_state(self, batch: int) -> Tensor:
        return torch.zeros(batch, self.n_agents, self.hidden, device=self.head.weight.device)  # [B, N, H]

    def forward(self, inputs: Tensor, h: Tensor) -> tuple[Tensor, Tensor]:
        """One time step: ``inputs [B, N, input_dim]``, ``h [B, N, H]`` -> ``(out [B, N, A], h')``."""
        encoded = self.encode.grouped_ids(inputs.transpose(0, 1), self.id_at).transpose(0, 1)
        h = self.cell(torch.relu(encoded), h)
        return self.head(h), h

    def unroll(self, inputs: Tensor, lengths: Tensor | None = None) -> Tensor:
        """Whole episodes from the zero state: ``inputs [B, T, N, input_dim] -> [B, T, N, A]``.

        With ``lengths [B]``, episode b has ``lengths[b]`` steps; later outputs are 0 and
        cost nothing.  Episodes are sorted by length so the ones still running at step t
        are a prefix of the batch (as in ``torch.nn.utils.rnn.pack_padded_sequence``):
        the work follows the steps that exist, not ``B * T``.  Only the hidden-to-hidden
        product is sequential; the encoder, the input gates and the head run over all
        steps at once, agent-major, as batched matrix products.
        """
        B, T, N, _ = inputs.shape
        dev = inputs.device
        lengths = torch.full((B,), T, device=dev) if lengths is None else lengths.long().clamp(0, T)
        order = torch.argsort(lengths, descending=True, stable=True)
        running = (lengths.index_select(0, order)[None, :] > torch.arange(T, device=dev)[:, None]).sum(
            1
        )  # [T]
        counts = [n for n in running.tolist() if n > 0]  # episodes still running at each step
        if not counts:
            return inputs.new_zeros(B, T, N, self.head.bias.shape[-1])
        slots = torch.cat(
            [t * B + torch.arange(n, device=dev) for t, n in enumerate(counts)]
        )  # [V] into (t, b)
        x = inputs.index_select(0, order).permute(2, 1, 0, 3).reshape(N, T * B, -1)  # [N, T*B, in]
        x = x.index_select(1, slots)  # [N, V, in]: only the steps that exist
        gates = self.cell.input_map.grouped(torch.relu(self.encode.grouped_ids(x, self.id_at)))  # [N, V, 3H]
        h = x.new_zeros(N, B, self.hidden)
        hidden = []
        for gi, n in zip(gates.split(counts, 1), counts):
            h = h[:, :n]
            h = self.cell.step_gates(gi, self.cell.hidden_map.grouped(h), h)  # [N, n, H]
            hidden.append(h)
        out = self.head.grouped(torch.cat(hidden, 1))  # [N, V, A]
        padded = out.new_zeros(N, T * B, out.shape[-1]).index_copy(1, slots, out)
        padded = padded.view(N, T, B, -1).permute(2, 1, 0, 3)  # [B, T, N, A], sorted order
        return padded.index_select(0, torch.argsort(order))


class AgentCritics(nn.Module):
    """Q_i(o_i, a_i) for every agent: three linear layers of width ``hidden`` (paper Section V-B).

    ``actions`` may be one-hot or a (straight-through) relaxed sample, so gradients reach
    the actors; output ``[..., N]``.  ``id_at`` as for :class:`RecurrentAgents`.
    """

    def __init__(
        self,
        n_agents: int,
        obs_dim: int,
        n_actions: int,
        hidden: int = 64,
        share: bool = False,
        id_at: int | None = None,
    ) -> None:
        super().__init__()
        groups = 1 if share else n_agents
        self.id_at = id_at
        self.layers = nn.ModuleList(
            [
                GroupedLinear(groups, obs_dim + n_actions, hidden),
                GroupedLinear(groups, hidden, hidden),
                GroupedLinear(groups, hidden, 1),
            ]
        )

    def forward(self, obs: Tensor, actions: Tensor) -> Tensor:
        """``obs [..., N, D]``, ``actions [..., N, A]`` -> ``Q_i [..., N]``."""
        lead, N = obs.shape[:-2], obs.shape[-2]
        x = torch.cat([obs, actions], -1).reshape(-1, N, obs.shape[-1] + actions.shape[-1]).transpose(0, 1)
        x = torch.relu(self.layers[0].grouped_ids(x, self.id_at))  # [N, M, H], agent-major
        x = torch.relu(self.layers[1].grouped(x))
        return self.layers[2].grouped(x).squeeze(-1).transpose(0, 1).reshape(*lead, N)


class FeedForwardAgents(nn.Module):
    """Linear -> ReLU -> Linear -> ReLU -> Linear for every agent (no recurrence): a drop-in
    for :class:`RecurrentAgents` where an agent's observation (and last action) is all it
    needs.  Same interface; the "hidden state" is an empty ``[B, N, 0]`` tensor, and
    ``unroll`` is one batched call over all steps (no sequential loop).
    """

    def __init__(
        self,
        n_agents: int,
        input_dim: int,
        n_actions: int,
        hidden: int = 64,
        share: bool = False,
        id_at: int | None = None,
    ) -> None:
        super().__init__()
        groups = 1 if share else n_agents
        self.n_agents, self.hidden, self.id_at = n_agents, 0, id_at
        self.encode = GroupedLinear(groups, input_dim, hidden)
        self.middle = GroupedLinear(groups, hidden, hidden)
        self.head = GroupedLinear(groups, hidden, n_actions)

    def initial_state(self, batch: int) -> Tensor:
        return torch.zeros(batch, self.n_agents, 0, device=self.head.weight.device)

    def forward(self, inputs: Tensor, h: Tensor) -> tuple[Tensor, Tensor]:
        """One time step: ``inputs [B, N, input_dim]`` -> ``(out [B, N, A], h)``."""
        return self.rows(inputs), h

    def rows(self, x: Tensor) -> Tensor:
        """``x [R, N, in] -> [R, N, A]``, agent-major batched products."""
        x = x.transpose(0, 1)  # [N, R, in]
        x = torch.relu(self.encode.grouped_ids(x, self.id_at))
        x = torch.relu(self.middle.grouped(x))
        return self.head.grouped(x).transpose(0, 1)

    def unroll(self, inputs: Tensor, lengths: Tensor | None = None) -> Tensor:
        B, T, N, D = inputs.shape
        return self.rows(inputs.reshape(B * T, N, D)).view(B, T, N, -1)


AgentNet = RecurrentAgents | FeedForwardAgents  # what acts: an actor or a Q-network per agent
AGENT_NETS = ("gru", "mlp")  # TrainConfig.agent_net: the paper's recurrent agents, or feed-forward


def agent_rows(net: AgentNet, inputs: Tensor, lengths: Tensor, rows: Tensor) -> Tensor:
    """The per-agent net's outputs at flat ``rows`` of the ``[B, T, ...]`` layout of ``inputs``:
    a recurrent net unrolls whole sequences and then picks the rows; a feed-forward net only
    evaluates the rows asked for."""
    if isinstance(net, FeedForwardAgents):
        return net.rows(inputs.reshape(-1, *inputs.shape[2:]).index_select(0, rows))
    out = net.unroll(inputs, lengths)
    return out.reshape(-1, *out.shape[2:]).index_select(0, rows)


def make_agents(
    kind: str,
    n_agents: int,
    input_dim: int,
    n_actions: int,
    hidden: int,
    share: bool,
    id_at: int | None = None,
) -> AgentNet:
    """The per-agent net of ``kind``: "gru" (the paper's) or "mlp" (feed-forward); ``id_at``
    where the inputs leave out the one-hot ids that ``input_dim`` counts."""
    if kind == "gru":
        return RecurrentAgents(n_agents, input_dim, n_actions, hidden, share, id_at)
    if kind == "mlp":
        return FeedForwardAgents(n_agents, input_dim, n_actions, hidden, share, id_at)
    raise ValueError(f"agent_net must be gru or mlp, got {kind!r}")
