"""Mixer properties (monotone inside N_kappa(J), blind outside) and batched networks
against plain per-agent and per-block loops."""

import networkx as nx
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from locfacmac.mixer import BlockMixers
from locfacmac.networks import AgentCritics, FeedForwardAgents, GroupedGRUCell, GroupedLinear, RecurrentAgents
from partitioning import Partition


@st.composite
def partitions_on_graphs(draw):
    n = draw(st.integers(2, 9))
    order = draw(st.permutations(list(range(n))))
    cuts = sorted(set(draw(st.lists(st.integers(1, n - 1), max_size=n - 1))))
    blocks = [order[a:b] for a, b in zip([0, *cuts], [*cuts, n])]
    edges = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=2 * n))
    graph = nx.Graph()
    graph.add_nodes_from(range(n))
    graph.add_edges_from((a, b) for a, b in edges if a != b)
    kappa = draw(st.integers(0, 2))
    return Partition(blocks, n), graph, kappa, draw(st.integers(0, 10_000))


@settings(max_examples=40, deadline=None)
@given(partitions_on_graphs())
def test_block_values_rise_with_neighbourhood_values_and_ignore_everyone_else(case):
    partition, graph, kappa, seed = case
    torch.manual_seed(seed)
    hoods = partition.neighbourhoods(graph, kappa)
    n = partition.n_agents
    mixers = BlockMixers(hoods, n, state_dim=5)
    q = torch.randn(6, n, requires_grad=True)
    state = torch.randn(6, 5)
    q_blocks = mixers(q, state)  # [6, K]
    for k, members in enumerate(hoods):
        (grad,) = torch.autograd.grad(q_blocks[:, k].sum(), q, retain_graph=True)
        inside = torch.zeros(n, dtype=torch.bool)
        inside[list(members)] = True
        assert (grad[:, inside] >= 0).all()
        assert (grad[:, ~inside] == 0).all()


@settings(max_examples=40, deadline=None)
@given(partitions_on_graphs())
def test_a_mixer_reading_its_neighbourhood_sees_no_other_agents_observation(case):
    partition, graph, kappa, seed = case
    torch.manual_seed(seed)
    hoods = partition.neighbourhoods(graph, kappa)
    n = partition.n_agents
    mixers = BlockMixers(hoods, n, state_dim=3, reads="neighbourhood")
    q = torch.randn(6, n, requires_grad=True)
    obs = torch.randn(6, n, 3, requires_grad=True)
    q_blocks = mixers(q, obs)  # [6, K]
    for k, members in enumerate(hoods):
        grad_q, grad_obs = torch.autograd.grad(q_blocks[:, k].sum(), (q, obs), retain_graph=True)
        inside = torch.zeros(n, dtype=torch.bool)
        inside[list(members)] = True
        assert (grad_q[:, inside] >= 0).all() and (grad_q[:, ~inside] == 0).all()
        assert (grad_obs[:, ~inside] == 0).all()
        assert (grad_obs[:, inside] != 0).any()


def test_batched_mixers_equal_a_loop_over_separate_single_block_mixers():
    torch.manual_seed(0)
    hoods = ((0, 1, 2), (1, 2, 3, 4), (4, 5))
    batched = BlockMixers(hoods, 6, state_dim=7)
    q, state = torch.randn(10, 6), torch.randn(10, 7)
    out = batched(q, state)
    for k, members in enumerate(hoods):
        alone = BlockMixers([tuple(range(len(members)))], len(members), state_dim=7)
        with torch.no_grad():
            for (name, p_alone), p_batched in zip(alone.named_parameters(), batched.parameters()):
                if name.endswith("weight") and p_alone.shape[-1] != p_batched.shape[-1]:
                    # hypernetwork output layer: keep this block's columns of its own width
                    m = len(members)
                    full = p_batched[k].view(p_batched.shape[1], batched.width, batched.embed)
                    p_alone.copy_(full[:, :m].reshape(p_alone.shape[1:]))
                elif name.endswith("bias") and p_alone.shape[-1] != p_batched.shape[-1]:
                    m = len(members)
                    p_alone.copy_(p_batched[k].view(batched.width, batched.embed)[:m].reshape(1, -1))
                else:
                    p_alone.copy_(p_batched[k : k + 1])
        expected = alone(q[:, list(members)], state)[:, 0]
        assert torch.allclose(out[:, k], expected, atol=1e-5)


def test_sum_mixer_adds_the_block():
    mixers = BlockMixers(((0, 1), (2,)), 3, state_dim=1, kind="sum")
    q = torch.tensor([[1.0, 2.0, 5.0]])
    assert mixers(q, torch.zeros(1, 1)).tolist() == [[3.0, 5.0]]


def test_grouped_linear_equals_one_linear_per_agent():
    torch.manual_seed(0)
    layer = GroupedLinear(4, 3, 2)
    x = torch.randn(5, 4, 3)
    loop = torch.stack([x[:, g] @ layer.weight[g] + layer.bias[g] for g in range(4)], 1)
    assert torch.allclose(layer(x), loop, atol=1e-6)


def test_grouped_gru_equals_torch_grucell_per_agent():
    torch.manual_seed(0)
    cell = GroupedGRUCell(3, 4, 5)
    x, h = torch.randn(2, 3, 4), torch.randn(2, 3, 5)
    out = cell(x, h)
    for g in range(3):
        ref = torch.nn.GRUCell(4, 5)
        with torch.no_grad():
            ref.weight_ih.copy_(cell.input_map.weight[g].T)
            ref.bias_ih.copy_(cell.input_map.bias[g])
            ref.weight_hh.copy_(cell.hidden_map.weight[g].T)
            ref.bias_hh.copy_(cell.hidden_map.bias[g])
        assert torch.allclose(out[:, g], ref(x[:, g], h[:, g]), atol=1e-6)


def test_agents_own_their_weights_unless_shared():
    torch.manual_seed(0)
    actors = RecurrentAgents(n_agents=3, input_dim=4, n_actions=2)
    same_input = torch.ones(1, 3, 4)
    logits, h = actors(same_input, actors.initial_state(1))
    assert logits.shape == (1, 3, 2) and h.shape == (1, 3, 64)
    assert not torch.allclose(logits[0, 0], logits[0, 1]), "unshared agents differ on the same input"
    shared = RecurrentAgents(n_agents=3, input_dim=4, n_actions=2, share=True)
    logits, _ = shared(same_input, shared.initial_state(1))
    assert torch.allclose(logits[0, 0], logits[0, 1]) and torch.allclose(logits[0, 1], logits[0, 2])
    critics = AgentCritics(n_agents=3, obs_dim=4, n_actions=2)
    q = critics(torch.randn(7, 3, 4), torch.nn.functional.one_hot(torch.randint(0, 2, (7, 3)), 2).float())
    assert q.shape == (7, 3)


@pytest.mark.parametrize("share", [True, False])
def test_an_id_row_added_is_the_one_hot_id_multiplied(share):
    # inputs [obs 3, last action 2, id 4, time 1]: the nets given id_at read them without the id
    torch.manual_seed(0)
    N, at = 4, 5
    full = torch.randn(6, 7, N, 10)
    full[..., at : at + N] = torch.eye(N)
    bare = torch.cat([full[..., :at], full[..., at + N :]], -1)
    actions = torch.randn(6 * 7, N, 2)
    for make in (
        lambda ids: RecurrentAgents(N, 10, 2, hidden=8, share=share, id_at=ids),
        lambda ids: FeedForwardAgents(N, 10, 2, hidden=8, share=share, id_at=ids),
    ):
        with_ids, plain = make(at), make(None)
        plain.load_state_dict(with_ids.state_dict())
        assert torch.allclose(with_ids.unroll(bare), plain.unroll(full), atol=1e-5)
        h = with_ids.initial_state(6)
        assert torch.allclose(with_ids(bare[:, 0], h)[0], plain(full[:, 0], h)[0], atol=1e-5)
    with_ids = AgentCritics(N, 10, 2, hidden=8, share=share, id_at=at)
    plain = AgentCritics(N, 10, 2, hidden=8, share=share)
    plain.load_state_dict(with_ids.state_dict())
    rows = (bare.reshape(-1, N, 6), full.reshape(-1, N, 10))
    assert torch.allclose(with_ids(rows[0], actions), plain(rows[1], actions), atol=1e-5)
