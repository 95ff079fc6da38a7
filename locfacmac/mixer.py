"""The block mixers of Loc-FACMAC and LOMAQ, all K of them in one batched call.

Block J's mixer sees the per-agent values Q_i of every agent in N_kappa(J) and the
global state s, and returns Q_J = F_J(s, {Q_i}) (paper Algorithm 1).  F_J is a
QMIX-style monotonic mixer: hypernetworks of the state give non-negative mixing
weights, so dQ_J/dQ_i >= 0.  Neighbourhoods have different sizes; they are padded to
the largest one with a constant 0 input (never an agent's Q_i), so an agent outside
N_kappa(J) has exactly zero influence on Q_J.  ``kind="sum"`` (VDN) adds the block's
inputs instead; with singleton blocks and kappa = 0 that is IQL's identity.
``kind="nonmonotonic"`` is the same hypernetwork mixer with signed weights, FACMAC's
option for its critic: there the actors, not an argmax over Q_J, choose the actions, so
nothing needs dQ_J/dQ_i >= 0 (the value learners refuse it).  ``kind="within_blocks"``
signs only the weights of a block's own members, and only in a block of two or more:
Q_J stays monotonic in a singleton's own value and in every value from outside the block,
so singletons get the monotonic mixer and a block whose neighbourhood is itself the
signed one, bit for bit.  Coordination inside a group needs the sign (the 2 x 2
hallway's members score only when they arrive together); a one-input mixer has nothing to
coordinate, and signed ones cost discrete VMAS navigation most of its return
(BENCHMARKS.md, "The recipe on the built-in envs").

What the hypernetworks read (``reads``): the global state s, as the paper writes F_J, or
``"neighbourhood"``: the observations of N_kappa(J) side by side, padded with zeros like
the values.  With the state, every one of the K mixers reads all of s, so a row costs
K x |s|, quadratic in N when blocks and state both grow with the team; the
neighbourhood's observations keep it linear (BENCHMARKS.md, "Locality at scale").
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from locfacmac.networks import GroupedLinear

MIXER_KINDS = ("qmix", "nonmonotonic", "within_blocks", "sum")
MIXER_READS = ("state", "neighbourhood")
# the value of the config's monotonic_mixer that picks within_blocks
OUTSIDE_BLOCKS = "outside_blocks"


def neighbourhood_index(neighbourhoods: Sequence[Sequence[int]], n_agents: int) -> Tensor:
    """``index [K, M]`` into ``[Q_0..Q_{N-1}, 0]``; padding points at the trailing zero."""
    width = max(len(members) for members in neighbourhoods)
    index = torch.full((len(neighbourhoods), width), n_agents, dtype=torch.long, device="cpu")
    for k, members in enumerate(neighbourhoods):
        index[k, : len(members)] = torch.tensor(list(members), dtype=torch.long, device="cpu")
    return index


def gather_block_inputs(agent_q: Tensor, index: Tensor) -> Tensor:
    """``[..., N] -> [..., K, M]``: each block's neighbourhood values, zero in the padding."""
    padded = torch.cat([agent_q, agent_q.new_zeros(*agent_q.shape[:-1], 1)], -1)
    # index_select on the flat index: far cheaper on CPU than advanced indexing
    return padded.index_select(-1, index.flatten()).view(*agent_q.shape[:-1], *index.shape)


def gather_block_features(features: Tensor, index: Tensor) -> Tensor:
    """``[R, N, D] -> [K, R, M * D]``: each block's neighbourhood features side by side,
    block-major, zeros in the padding (``index`` from :func:`neighbourhood_index`)."""
    R, _, D = features.shape
    padded = torch.cat([features, features.new_zeros(R, 1, D)], 1)
    K, M = index.shape
    return padded.index_select(1, index.flatten()).view(R, K, M * D).transpose(0, 1)


def signed_slots(
    blocks: Sequence[Sequence[int]], neighbourhoods: Sequence[Sequence[int]], width: int
) -> tuple[Tensor, Tensor]:
    """``within_blocks``'s signs: ``first [K, M]``, the neighbourhood slots that hold a member
    of a block of two or more, and ``second [K]``, the blocks whose every slot does (a
    second-layer weight reaches every input, so it is signed only there)."""
    first = torch.zeros(len(neighbourhoods), width, dtype=torch.bool, device="cpu")
    second = torch.zeros(len(neighbourhoods), dtype=torch.bool, device="cpu")
    for k, (members, around) in enumerate(zip(blocks, neighbourhoods, strict=True)):
        if len(members) >= 2:
            first[k, : len(around)] = torch.tensor([i in members for i in around], device="cpu")
            second[k] = set(around) <= set(members)
    return first, second


class BlockMixers(nn.Module):
    """K block mixers over padded kappa-hop neighbourhoods: ``(Q_i [..., N], s [..., S]) -> Q_J [..., K]``;
    with ``reads="neighbourhood"`` the second input is the agents' observations ``[..., N, D]``
    and ``state_dim`` is D.  ``blocks`` (the members of each, in the neighbourhoods' order) is
    what ``kind="within_blocks"`` signs."""

    def __init__(
        self,
        neighbourhoods: Sequence[Sequence[int]],
        n_agents: int,
        state_dim: int,
        kind: str = "qmix",
        embed: int = 32,
        hyper_embed: int = 64,
        reads: str = "state",
        blocks: Sequence[Sequence[int]] | None = None,
    ) -> None:
        super().__init__()
        if kind not in MIXER_KINDS:
            raise ValueError(f"mixer kind must be one of {MIXER_KINDS}, got {kind!r}")
        if reads not in MIXER_READS:
            raise ValueError(f"mixer reads must be one of {MIXER_READS}, got {reads!r}")
        index = neighbourhood_index(neighbourhoods, n_agents)
        self.register_buffer("index", index)  # [K, M]
        first = second = None
        if kind == "within_blocks":
            if blocks is None:
                raise ValueError("the within_blocks mixer needs the blocks")
            first, second = signed_slots(blocks, neighbourhoods, index.shape[1])
            # [K, 1, M, 1] and [K, 1, 1]: they broadcast over rows and embeddings
            first, second = first[:, None, :, None], second[:, None, None]
        # derived from the partition, so not saved: older checkpoints load as they were
        self.register_buffer("signed_first", first, persistent=False)
        self.register_buffer("signed_second", second, persistent=False)
        self.kind, self.reads = kind, reads
        K, M = index.shape
        self.blocks, self.width, self.embed = K, M, embed
        if reads == "neighbourhood":
            state_dim *= M
        if kind != "sum":
            # Hypernetworks Linear -> ReLU -> Linear of the state, one set per block.
            self.w1 = nn.ModuleList(
                [GroupedLinear(K, state_dim, hyper_embed), GroupedLinear(K, hyper_embed, M * embed)]
            )
            self.w2 = nn.ModuleList(
                [GroupedLinear(K, state_dim, hyper_embed), GroupedLinear(K, hyper_embed, embed)]
            )
            self.b1 = GroupedLinear(K, state_dim, embed)
            self.v = nn.ModuleList([GroupedLinear(K, state_dim, embed), GroupedLinear(K, embed, 1)])

    def mixing_weight(self, raw: Tensor, signed: Tensor | None = None) -> Tensor:
        """The hypernetworks' output as mixing weights: made non-negative for ``qmix``
        (monotonic Q_J), left signed for ``nonmonotonic``, and for ``within_blocks`` left
        signed where ``signed`` (that layer's mask) says."""
        if self.kind == "within_blocks":
            return torch.where(signed, raw, raw.abs())
        return raw.abs() if self.kind == "qmix" else raw

    def forward(self, agent_q: Tensor, state: Tensor) -> Tensor:
        q = gather_block_inputs(agent_q, self.index)  # [..., K, M], padding already 0
        if self.kind == "sum":
            return q.sum(-1)
        lead, K, M, E = q.shape[:-2], self.blocks, self.width, self.embed
        q = q.reshape(-1, K, M).transpose(0, 1)  # [K, R, M], block-major for batched products
        if self.reads == "neighbourhood":
            s = gather_block_features(state.reshape(q.shape[1], *state.shape[-2:]), self.index)  # [K, R, M*D]
        else:
            s = state.reshape(-1, state.shape[-1])  # [R, S], read by every block's hypernetworks

        def read(layer: GroupedLinear) -> Tensor:
            return layer.grouped(s) if self.reads == "neighbourhood" else layer.shared_input(s)

        # No mask on w1: padded inputs are the constant 0, so padded weights neither change
        # Q_J nor receive gradient.  A broadcast product, not einsum: einsum makes K*R
        # tiny matrix products of it.
        w1 = self.w1[1].grouped(torch.relu(read(self.w1[0]))).view(K, -1, M, E)  # [K, R, M, E]
        w1 = self.mixing_weight(w1, self.signed_first)
        hidden = F.elu((q[..., None] * w1).sum(-2) + read(self.b1))  # [K, R, E]
        w2 = self.w2[1].grouped(torch.relu(read(self.w2[0])))
        w2 = self.mixing_weight(w2, self.signed_second)  # [K, R, E]
        v = self.v[1].grouped(torch.relu(read(self.v[0]))).squeeze(-1)  # [K, R]
        out = (hidden * w2).sum(-1) + v  # [K, R]
        return out.transpose(0, 1).reshape(*lead, K)
