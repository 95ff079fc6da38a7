"""Learning from pieces of episodes (``chunk_len``), the feed-forward agent nets, the
time limit as a terminal step where the nets read the time, and a fixed replay ratio."""

import pytest
import torch

from locfacmac.acting import AgentActor
from locfacmac.buffer import EpisodeBatch, EpisodeBuffer, collect_episodes
from locfacmac.learners.common import td_targets
from locfacmac.learners.inputs import InputSpec
from locfacmac.networks import FeedForwardAgents, agent_rows
from locfacmac.train_config import resolve_train_config
from locfacmac.training import Progress, build_run, updates_due

LENGTHS = [3, 7, 10, 1]
T, N, A = 10, 2, 3


def numbered_buffer():
    """Episodes of ``LENGTHS`` steps whose observation at step t of episode e is (e, t) and
    whose agents' actions at step t are (t % A, (t + e) % A)."""
    k = len(LENGTHS)
    obs = torch.zeros(k, T + 1, N, 2)
    actions = torch.zeros(k, T, N, dtype=torch.long)
    mask = torch.zeros(k, T)
    for e, n in enumerate(LENGTHS):
        obs[e, :, :, 0] = e
        obs[e, :, :, 1] = torch.arange(T + 1.0)[:, None]
        actions[e, :n, 0] = torch.arange(n) % A
        actions[e, :n, 1] = (torch.arange(n) + e) % A
        mask[e, :n] = 1
    episodes = EpisodeBatch(
        obs, obs[:, :, 0, :], actions, mask[..., None].expand(k, T, N) * 1.0, torch.zeros(k, T), mask
    )
    buffer = EpisodeBuffer(8, T, N, 2, 2)
    buffer.insert(episodes)
    return buffer, episodes


def test_pieces_are_the_stored_steps_with_the_action_before_them_and_a_burn_in_the_losses_skip():
    buffer, episodes = numbered_buffer()
    batch = buffer.sample_chunks(512, 4, 2, torch.Generator().manual_seed(0))
    assert batch.obs.shape == (512, 7, N, 2) and batch.mask.shape == (512, 6)
    for b in range(512):
        e, first, n = int(batch.obs[b, 0, 0, 0]), int(batch.start[b]), int(batch.mask[b].sum())
        assert n >= 1 and first + n <= LENGTHS[e]
        assert torch.equal(batch.obs[b, : n + 1], episodes.obs[e, first : first + n + 1])
        assert torch.equal(batch.actions[b, :n], episodes.actions[e, first : first + n])
        expected = episodes.actions[e, first - 1] if first > 0 else torch.full((N,), -1)
        assert torch.equal(batch.prev_action[b], expected)
        learned = batch.loss_mask[b].nonzero().squeeze(1)
        assert 1 <= len(learned) <= 4 and (batch.mask[b, learned] == 1).all()
        # the 2 steps before the learned ones (fewer at an episode's start) only warm up
        assert int(learned[0]) == min(2, first + int(learned[0]))


def test_every_stored_step_is_learned_from_equally_often():
    buffer, _ = numbered_buffer()
    counts = torch.zeros(len(LENGTHS), T)
    gen = torch.Generator().manual_seed(1)
    for _ in range(40):
        batch = buffer.sample_chunks(256, 4, 2, gen)
        t = batch.start[:, None] + torch.arange(6)[None]
        e = batch.obs[:, :1, 0, 0].long().expand(-1, 6)
        counts.index_put_(
            (e[batch.loss_mask > 0], t[batch.loss_mask > 0]), torch.tensor(1.0), accumulate=True
        )
    stored = torch.cat([counts[e, :n] for e, n in enumerate(LENGTHS)])
    assert counts.sum() == stored.sum(), "no padded step is ever learned from"
    assert stored.min() > 0.8 * stored.mean() and stored.max() < 1.2 * stored.mean()


@pytest.mark.parametrize("time", ["none", "fraction_onehot"])
def test_a_piece_reads_what_its_steps_read_in_the_whole_episode(time):
    buffer, episodes = numbered_buffer()
    spec = InputSpec(obs_dim=2, n_agents=N, n_actions=A, episode_limit=T, agent_id=True, time=time)
    whole = spec.episodes(episodes.obs, episodes.actions)
    whole_states = spec.episode_states(episodes.state)
    batch = buffer.sample_chunks(64, 3, 1, torch.Generator().manual_seed(2))
    pieces = spec.episodes(batch.obs, batch.actions, batch.start, batch.prev_action)
    states = spec.episode_states(batch.state, batch.start)
    for b in range(64):
        e, first, n = int(batch.obs[b, 0, 0, 0]), int(batch.start[b]), int(batch.mask[b].sum())
        assert torch.equal(pieces[b, : n + 1], whole[e, first : first + n + 1])
        assert torch.equal(states[b, : n + 1], whole_states[e, first : first + n + 1])


def test_with_the_time_read_the_step_that_reaches_the_limit_is_not_bootstrapped():
    batch = EpisodeBatch(
        torch.zeros(1, 4, 1, 1),
        torch.zeros(1, 4, 1),
        torch.zeros(1, 3, 1, dtype=torch.long),
        torch.ones(1, 3, 1),
        torch.zeros(1, 3),
        torch.ones(1, 3),
    )
    values = torch.full((1, 4, 1), 10.0)
    config = type("C", (), {"gamma": 0.5, "td_lambda": 0.0})()
    member = torch.ones(1, 1)
    assert td_targets(batch, values, member, config)[0, :, 0].tolist() == [6.0, 6.0, 6.0]
    assert td_targets(batch, values, member, config, time_limit=3)[0, :, 0].tolist() == [6.0, 6.0, 1.0]
    piece = EpisodeBatch(
        *(getattr(batch, f) for f in ("obs", "state", "actions", "rewards", "terminated", "mask")),
        start=torch.tensor([1]),
    )
    assert td_targets(piece, values, member, config, time_limit=3)[0, :, 0].tolist() == [6.0, 1.0, 1.0]


def test_feed_forward_agents_give_the_same_rows_whole_or_picked():
    torch.manual_seed(0)
    net = FeedForwardAgents(3, 5, 4, hidden=8, share=False)
    inputs = torch.randn(2, 6, 3, 5)
    rows = torch.tensor([0, 4, 7, 11])
    whole = net.unroll(inputs).reshape(12, 3, 4)
    assert torch.allclose(agent_rows(net, inputs, torch.tensor([6, 6]), rows), whole[rows])
    out, h = net(inputs[:, 2], net.initial_state(2))
    assert torch.allclose(out, net.unroll(inputs)[:, 2]) and h.shape == (2, 3, 0)


def small(**overrides):
    env_args = {"groups": [[0, 1], [2, 3]], "chain_length": 2, "episode_limit": 10}
    return resolve_train_config(
        {
            "env": "hallway",
            "env_args": env_args,
            "steps": 400,
            "num_envs": 4,
            "buffer_episodes": 32,
            "test_episodes": 4,
            **overrides,
        }
    )


@pytest.mark.parametrize(
    ("alg", "net"), [("locfacmac", "mlp"), ("lomaq", "mlp"), ("locfacmac", "gru"), ("lomaq", "gru")]
)
def test_both_learners_train_on_pieces_with_either_agent_net(alg, net):
    run = build_run(small(alg=alg, agent_net=net, chunk_len=4, burn_in=2, batch_size=16))
    actor = AgentActor(run.learner.policy, run.learner.inputs)
    actor.reset(run.env.num_envs)
    run.buffer.insert(collect_episodes(run.env, lambda obs, s, t: actor(obs, 0.5, run.generator)))
    before = [p.detach().clone() for p in run.learner.policy.parameters()]
    batch = run.buffer.sample_chunks(16, 4, 2, run.generator)
    losses = run.learner.update(batch, run.generator)
    assert all(torch.isfinite(torch.tensor(v)) for v in losses.values())
    assert any(not torch.equal(a, b) for a, b in zip(before, run.learner.policy.parameters()))


def test_a_replay_ratio_gives_updates_in_proportion_to_env_steps():
    config = small(updates_per_kstep=2.5)
    state = Progress()
    total = sum(updates_due(config, state, steps) for steps in [240, 100, 37, 1000, 623])
    assert total == int(2.5 * 2000 / 1000)
    assert updates_due(small(updates_per_iteration=3), Progress(), 10) == 3
