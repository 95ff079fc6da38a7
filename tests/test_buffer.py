"""Episode collection over parallel copies and the ring buffer."""

import pytest
import torch

from locfacmac.buffer import EpisodeBatch, EpisodeBuffer, collect_episodes
from locfacmac.envs import make_env


def test_collected_episodes_match_the_env_and_mask_after_the_end():
    env = make_env(
        "hallway",
        num_envs=16,
        seed=0,
        groups=[[0, 1], [2]],
        chain_length=2,
        episode_limit=20,
        autoreset_mode="disabled",
    )
    gen = torch.Generator().manual_seed(0)
    batch = collect_episodes(env, lambda obs, state, t: env.random_actions(gen))
    lengths = batch.mask.sum(1)
    assert (lengths >= 1).all() and (lengths <= 20).all()
    assert (lengths < 20).any(), "some hallway episodes terminate early under a random policy"
    for b in range(16):
        n = int(lengths[b])
        assert batch.mask[b, :n].eq(1).all() and batch.mask[b, n:].eq(0).all()
        assert batch.rewards[b, n:].abs().sum() == 0, "nothing is earned after the end"
        if n < 20:  # ended early, so it terminated, on its last step and only there
            assert batch.terminated[b, n - 1] == 1 and batch.terminated[b].sum() == 1
    # rewards are the env's local ones: every scored group pays exactly 1 in total
    assert torch.allclose(batch.rewards.sum((1, 2)), batch.rewards.sum((1, 2)).round())


def test_buffer_is_a_ring_and_samples_distinct_trimmed_episodes():
    env = make_env(
        "multi_cartpole", num_envs=4, seed=0, n_agents=2, episode_limit=30, autoreset_mode="disabled"
    )
    buffer = EpisodeBuffer(
        capacity=6, episode_limit=30, n_agents=2, obs_dim=env.obs_dim, state_dim=env.state_dim
    )
    gen = torch.Generator().manual_seed(1)
    batches = [collect_episodes(env, lambda o, s, t: env.random_actions(gen)) for _ in range(3)]
    for batch in batches:
        buffer.insert(batch)
    assert len(buffer) == 6 and buffer.cursor == 0
    # batch 0 went to slots 0-3, batch 1 to 4,5,0,1 and batch 2 to 2-5: batch 0 is gone
    assert torch.equal(buffer.storage.actions[2:6], batches[2].actions)
    assert torch.equal(buffer.storage.actions[0:2], batches[1].actions[2:4])
    sample = buffer.sample(5, torch.Generator().manual_seed(0))
    assert sample.size == 5
    assert sample.actions.shape[1] == int(sample.mask.sum(1).max())
    rows = {tuple(r.flatten().tolist()) for r in sample.obs[:, 0]}
    assert len(rows) == 5, "episodes are sampled without replacement"


def test_buffer_state_round_trip_keeps_every_step_of_every_episode_and_nothing_past_them():
    env = make_env(
        "hallway",
        num_envs=6,
        seed=0,
        groups=[[0, 1], [2]],
        chain_length=2,
        episode_limit=30,
        autoreset_mode="disabled",
    )
    buffer = EpisodeBuffer(8, 30, 3, env.obs_dim, env.state_dim)
    gen = torch.Generator().manual_seed(2)
    for _ in range(2):
        buffer.insert(collect_episodes(env, lambda o, s, t: env.random_actions(gen)))
    saved = buffer.state_dict()
    stored_steps = int(buffer.storage.mask[:8].sum())
    assert saved["data"]["actions"].shape[0] == stored_steps < 8 * 30, (
        "only the steps that happened are saved"
    )
    copy = EpisodeBuffer(8, 30, 3, env.obs_dim, env.state_dim)
    copy.load_state_dict(saved)
    a = buffer.sample(8, torch.Generator().manual_seed(3))
    b = copy.sample(8, torch.Generator().manual_seed(3))
    assert torch.equal(a.mask, b.mask) and torch.equal(a.terminated, b.terminated)
    seen = torch.cat([torch.ones(8, 1), a.mask], 1)[..., None, None]  # observations up to each episode's end
    assert torch.equal(a.obs * seen, b.obs) and torch.equal(a.state * seen[..., 0], b.state)
    assert torch.equal(a.rewards, b.rewards) and torch.equal(a.actions * a.mask[..., None].long(), b.actions)
    assert (copy.cursor, len(copy)) == (buffer.cursor, len(buffer))


def test_collection_needs_disabled_autoreset():
    env = make_env("bcn", num_envs=2)
    with pytest.raises(ValueError, match="autoreset_mode='disabled'"):
        collect_episodes(env, lambda o, s, t: env.random_actions())


def marked_episodes(marks, rewarded):
    """One-step episodes whose only observation value is ``marks``; reward 1 where ``rewarded``."""
    k = len(marks)
    rewards = torch.zeros(k, 1, 1)
    rewards[torch.tensor(rewarded, dtype=torch.bool)] = 1.0
    return EpisodeBatch(
        obs=torch.tensor(marks, dtype=torch.float32).view(k, 1, 1, 1).expand(k, 2, 1, 1).clone(),
        state=torch.zeros(k, 2, 1),
        actions=torch.zeros(k, 1, 1, dtype=torch.long),
        rewards=rewards,
        terminated=torch.ones(k, 1),
        mask=torch.ones(k, 1),
    )


def held_marks(buffer):
    return sorted(int(v) for v in buffer.storage.obs[: len(buffer), 0, 0, 0])


def test_a_reserve_keeps_rewarding_episodes_past_their_turn_and_no_more_of_them_than_it_holds():
    buffer = EpisodeBuffer(capacity=4, episode_limit=1, n_agents=1, obs_dim=1, state_dim=1, reserve=2)
    buffer.insert(marked_episodes([0, 1, 2, 3], [True, False, False, False]))
    buffer.insert(marked_episodes([4, 5], [False, False]))
    assert held_marks(buffer) == [0, 3, 4, 5]  # the oldest unrewarded ones (1, 2) went, 0 stayed
    buffer.insert(marked_episodes([6, 7], [True, True]))
    assert held_marks(buffer) == [0, 5, 6, 7]  # 3 and 4 went
    buffer.insert(marked_episodes([8], [True]))
    # three rewarding episodes held, the reserve is two: the oldest of them (0) loses its place
    assert held_marks(buffer) == [5, 6, 7, 8]
    saved = buffer.state_dict()
    again = EpisodeBuffer(capacity=4, episode_limit=1, n_agents=1, obs_dim=1, state_dim=1, reserve=2)
    again.load_state_dict(saved)
    buffer.insert(marked_episodes([9], [False]))
    again.insert(marked_episodes([9], [False]))
    assert held_marks(again) == held_marks(buffer) == [6, 7, 8, 9]


def test_without_a_reserve_the_oldest_episode_goes_whatever_it_earned():
    buffer = EpisodeBuffer(capacity=2, episode_limit=1, n_agents=1, obs_dim=1, state_dim=1)
    buffer.insert(marked_episodes([0, 1], [True, False]))
    buffer.insert(marked_episodes([2], [False]))
    assert held_marks(buffer) == [1, 2]
