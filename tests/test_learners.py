"""The learners' maths: block targets, the FACMAC/Loc-FACMAC identity, packed unrolls, and
every algorithm of the registry training and round-tripping its state."""

import copy
import dataclasses

import pytest
import torch

from locfacmac.algorithms import ALGORITHMS
from locfacmac.buffer import collect_episodes
from locfacmac.envs import make_env
from locfacmac.learners import build_learner, learner_state, load_learner_state
from locfacmac.learners.common import Steps, block_rewards, membership, straight_through_gumbel
from locfacmac.networks import RecurrentAgents
from locfacmac.train_config import resolve_train_config
from locfacmac.training import build_run, train
from partitioning.spec import PartitionSpec

SMALL = {"groups": [[0, 1], [2, 3, 4]], "chain_length": 3, "episode_limit": 12}


def small_config(**overrides):
    base = dict(
        env="hallway",
        env_args=SMALL,
        steps=400,
        num_envs=8,
        batch_size=8,
        log_interval=200,
        checkpoint_interval=200,
        test_episodes=4,
        buffer_episodes=64,
        epsilon_anneal_steps=300,
    )
    base.update(overrides)
    return resolve_train_config(base)


def random_batch(env, seed=0):
    gen = torch.Generator().manual_seed(seed)
    return collect_episodes(env, lambda o, s, t: env.random_actions(gen))


def test_block_rewards_are_the_sums_of_their_members_local_rewards():
    rewards = torch.arange(2 * 3 * 5, dtype=torch.float).view(2, 3, 5)
    blocks = ((0, 3), (1,), (2, 4))
    summed = block_rewards(rewards, membership(blocks, 5))
    for k, block in enumerate(blocks):
        assert torch.equal(summed[..., k], rewards[..., list(block)].sum(-1))


@pytest.mark.parametrize("alg", ["locfacmac", "lomaq"])
def test_with_gamma_zero_each_block_target_is_exactly_its_summed_local_reward(alg):
    config = small_config(alg=alg, partition="groups", gamma=0.0)
    run = build_run(config)
    batch = random_batch(make_env("hallway", 16, seed=3, autoreset_mode="disabled", **SMALL)).trimmed()
    while batch.rewards.sum() == 0:  # make sure some group scored
        batch = random_batch(
            make_env("hallway", 16, seed=int(torch.randint(100, (1,))), autoreset_mode="disabled", **SMALL)
        ).trimmed()
    steps = Steps.of(batch.mask)
    inputs = run.learner.inputs.episodes(batch.obs, batch.actions)
    if alg == "lomaq":
        q = run.learner.policy.unroll(inputs, batch.input_lengths)
        targets = run.learner.targets(batch, steps, inputs, q)
    else:
        targets = run.learner.targets(batch, steps, inputs)
    expected = torch.stack([batch.rewards[..., [0, 1]].sum(-1), batch.rewards[..., [2, 3, 4]].sum(-1)], -1)
    assert torch.equal(targets * batch.mask[..., None], expected * batch.mask[..., None])


def test_locfacmac_over_one_block_is_facmac(tmp_path):
    a = train(small_config(alg="locfacmac", partition="single"), tmp_path / "a", show_progress=False)
    b = train(small_config(alg="facmac"), tmp_path / "b", show_progress=False)
    assert a.updates == b.updates > 0
    strip = lambda text: [line.split(",")[:3] + line.split(",")[4:-1] for line in text.splitlines()]  # noqa: E731
    assert strip((tmp_path / "a/metrics.csv").read_text()) == strip((tmp_path / "b/metrics.csv").read_text())
    wa = torch.load(tmp_path / "a/final.pt", weights_only=True)["learner"]
    wb = torch.load(tmp_path / "b/final.pt", weights_only=True)["learner"]
    for net in wa:
        for key in wa[net]:
            assert torch.equal(wa[net][key], wb[net][key]), (net, key)


def test_packed_unroll_equals_step_by_step_and_ignores_steps_past_each_episode():
    torch.manual_seed(0)
    net = RecurrentAgents(3, 4, 2, hidden=8)
    inputs = torch.randn(5, 7, 3, 4)
    lengths = torch.tensor([7, 2, 5, 1, 7])
    packed = net.unroll(inputs, lengths)
    h = net.initial_state(5)
    for t in range(7):
        out, h = net(inputs[:, t], h)
        live = lengths > t
        assert torch.allclose(packed[live, t], out[live], atol=1e-5)
        assert torch.equal(packed[~live, t], torch.zeros_like(out[~live]))
    changed = inputs.clone()
    changed[1, 2:] = 99.0  # beyond episode 1's two steps
    assert torch.equal(net.unroll(changed, lengths), packed)


def test_straight_through_gumbel_is_one_hot_with_the_softmax_gradient():
    logits = torch.randn(4, 3, requires_grad=True)
    sample = straight_through_gumbel(logits, 1.0, torch.Generator().manual_seed(0))
    assert torch.equal(sample.sum(-1), torch.ones(4)) and set(sample.detach().unique().tolist()) <= {0.0, 1.0}
    (sample * torch.arange(3.0)).sum().backward()
    assert logits.grad is not None and logits.grad.abs().sum() > 0


def test_uniform_play_without_the_net_draws_what_the_actor_draws_at_epsilon_one():
    from locfacmac.acting import AgentActor, exploration_draws
    from locfacmac.learners.inputs import InputSpec

    net = RecurrentAgents(5, 9, 3)
    actor = AgentActor(net, InputSpec(obs_dim=6, n_agents=5, n_actions=3, episode_limit=10))
    actor.reset(6)
    obs = torch.zeros(6, 5, 6)
    by_actor, by_draws = torch.Generator().manual_seed(4), torch.Generator().manual_seed(4)
    for _ in range(3):
        assert torch.equal(actor(obs, 1.0, by_actor), exploration_draws((6, 5), 3, by_draws)[1])


@pytest.mark.parametrize("alg", list(ALGORITHMS))
def test_every_algorithm_trains_and_round_trips_its_state(alg):
    config = small_config(alg=alg)
    run = build_run(config)
    batch = random_batch(run.env)
    before = {k: v.clone() for k, v in run.learner.policy.state_dict().items()}
    losses = run.learner.update(batch, run.generator)
    assert all(torch.isfinite(torch.tensor(v)) for v in losses.values())
    after = run.learner.policy.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before), "the policy net was not updated"
    twin = build_learner(run.task, dataclasses.replace(config, seed=1))
    load_learner_state(twin, copy.deepcopy(learner_state(run.learner)))  # as if saved to a file
    for (name, a), b in zip(learner_state(run.learner).items(), learner_state(twin).values()):
        if "optimiser" not in name:
            assert all(torch.equal(a[k], b[k]) for k in a), name
    g1, g2 = torch.Generator().manual_seed(5), torch.Generator().manual_seed(5)
    assert run.learner.update(batch, g1) == twin.update(batch, g2)


def test_baselines_fix_their_partition_and_kappa():
    named = PartitionSpec.named
    assert small_config(alg="qmix").partition == named("single")
    assert small_config(alg="iql").partition == named("singletons") and small_config(alg="iql").kappa == 0
    assert (
        small_config(alg="locfacmac").partition == named("groups")
        and small_config(alg="locfacmac").kappa == 1
    )
    assert resolve_train_config({"env": "multi_cartpole", "alg": "lomaq"}).partition == named("singletons")


@pytest.mark.parametrize(
    ("env", "anneal", "batch", "lr"),
    [("hallway", 100_000, 64, 0.0005), ("multi_cartpole", 20_000, 128, 0.008), ("bcn", 100_000, 128, 0.0005)],
)
def test_the_paper_profile_is_the_papers_table(env, anneal, batch, lr):
    c = resolve_train_config({"env": env, "profile": "paper"})
    assert (c.epsilon_anneal_steps, c.batch_size, c.critic_lr) == (anneal, batch, lr)
    assert (
        c.epsilon_start,
        c.epsilon_finish,
        c.gamma,
        c.kappa,
        c.actor_lr,
        c.td_lambda,
        c.target_update_rate,
    ) == (1.0, 0.05, 0.99, 1, 0.0025, 0.2, 0.5)
    assert (c.hidden, c.critic_hidden, c.mixing_embed, c.share_params) == (64, 64, 32, False)


def test_thirty_two_agents_in_thirty_two_blocks_train_without_code_changes(tmp_path):
    config = resolve_train_config(
        dict(
            env="multi_cartpole",
            env_args={"n_agents": 32, "episode_limit": 20},
            alg="locfacmac",
            partition="singletons",
            steps=300,
            num_envs=4,
            batch_size=4,
            updates_per_iteration=4,
            log_interval=150,
            test_episodes=2,
            buffer_episodes=16,
        )
    )
    result = train(config, tmp_path, show_progress=False)
    header = (tmp_path / "metrics.csv").read_text().splitlines()[0].split(",")
    assert [c for c in header if c.startswith("block_return_")] == [f"block_return_{k}" for k in range(32)]
    assert result.updates > 0
    hoods = torch.load(tmp_path / "final.pt", weights_only=True)["task"]["neighbourhoods"]
    assert list(hoods[0]) == [0, 1] and list(hoods[5]) == [4, 5, 6] and list(hoods[31]) == [30, 31]
