"""The learners' options beyond the paper: time inputs, optimistic TD weighting, the
actor-critic's non-monotonic mixer and delayed policy updates, and exploration drawn per
block."""

import pytest
import torch

from groundwork.errors import InvalidInput
from locfacmac.acting import AgentActor, exploration_draws
from locfacmac.buffer import collect_episodes
from locfacmac.learners.common import block_td_loss
from locfacmac.learners.inputs import InputSpec
from locfacmac.mixer import BlockMixers
from locfacmac.networks import FeedForwardAgents
from locfacmac.train_config import resolve_train_config
from locfacmac.training import build_run, training_actor

SMALL = {"groups": [[0, 1], [2, 3, 4]], "chain_length": 3, "episode_limit": 12}


def small(**overrides):
    return resolve_train_config(
        {
            "env": "hallway",
            "env_args": SMALL,
            "steps": 200,
            "num_envs": 4,
            "batch_size": 4,
            "buffer_episodes": 16,
            "test_episodes": 4,
            **overrides,
        }
    )


@pytest.mark.parametrize(
    ("time", "width"), [("none", 0), ("fraction", 1), ("onehot", 11), ("fraction_onehot", 12)]
)
def test_time_features_encode_the_step(time, width):
    spec = InputSpec(obs_dim=3, n_agents=2, n_actions=4, episode_limit=10, time=time)
    features = spec.time_features(torch.tensor([0, 5, 10]))
    assert features.shape == (3, width) and spec.dim == 3 + 4 + width
    if "fraction" in time:
        assert features[:, 0].tolist() == [0.0, 0.5, 1.0]
    if "onehot" in time:
        assert features[:, -11:].argmax(-1).tolist() == [0, 5, 10] and features[:, -11:].sum().item() == 3


@pytest.mark.parametrize("time", ["fraction", "onehot"])
def test_what_an_agent_reads_while_acting_is_what_it_is_trained_on(time):
    run = build_run(small(alg="locfacmac", time_input=time, agent_id=True))
    spec = run.learner.inputs
    seen = []
    actor = AgentActor(run.learner.policy, spec)
    actor.reset(run.env.num_envs)

    def act(obs, state, t):
        seen.append(spec.step(obs, actor.last, actor.t))
        return actor(obs, 0.3, run.generator)

    batch = collect_episodes(run.env, act)
    episodes = spec.episodes(batch.obs, batch.actions)  # [B, T+1, N, in]
    for t, step in enumerate(seen):
        assert torch.equal(step, episodes[:, t])
    states = spec.episode_states(batch.state)
    assert states.shape[-1] == run.env.state_dim + spec.time_dim


def test_optimistic_weighting_weighs_only_the_errors_below_the_target():
    q = torch.tensor([[1.0, 2.0], [3.0, 0.0]], requires_grad=True)
    targets = torch.tensor([[2.0, 1.0], [3.5, -1.0]])  # errors +1, -1, +0.5, -1
    assert block_td_loss(q, targets).item() == pytest.approx((1 + 1 + 0.25 + 1) / 2)
    assert block_td_loss(q, targets, 0.1).item() == pytest.approx((1 + 0.1 + 0.25 + 0.1) / 2)
    block_td_loss(q, targets, 0.1).backward()
    assert torch.allclose(q.grad, torch.tensor([[-1.0, 0.1], [-0.5, 0.1]]))  # d/dq of w (y - q)^2 / 2 rows


def test_only_the_non_monotonic_mixer_can_lower_a_block_value_as_an_agent_value_rises():
    torch.manual_seed(0)
    hoods, state = [(0, 1, 2)], torch.randn(256, 5)
    slopes = {}
    for kind in ("qmix", "nonmonotonic"):
        mixer = BlockMixers(hoods, 3, 5, kind)
        q = torch.randn(256, 3, requires_grad=True)
        mixer(q, state).sum().backward()
        slopes[kind] = q.grad
    assert (slopes["qmix"] >= 0).all()
    assert (slopes["nonmonotonic"] < 0).any()


def mixer_pair(hoods, blocks, kind, n=4, state_dim=5):
    """A ``within_blocks`` mixer and a ``kind`` one with the same weights."""
    torch.manual_seed(0)
    signed = BlockMixers(hoods, n, state_dim, "within_blocks", blocks=blocks)
    other = BlockMixers(hoods, n, state_dim, kind)
    other.load_state_dict(signed.state_dict())
    return signed, other


def test_signing_within_blocks_is_the_monotonic_mixer_on_singletons_and_the_signed_one_on_closed_groups():
    q, state = torch.randn(64, 4), torch.randn(64, 5)
    signed, monotonic = mixer_pair([(0, 1), (1, 0, 2), (2, 1, 3), (3, 2)], [(0,), (1,), (2,), (3,)], "qmix")
    assert torch.equal(signed(q, state), monotonic(q, state))
    signed, nonmonotonic = mixer_pair([(0, 1), (2, 3)], [(0, 1), (2, 3)], "nonmonotonic")
    assert torch.equal(signed(q, state), nonmonotonic(q, state))


def test_signing_within_blocks_keeps_a_block_value_monotonic_in_the_values_from_outside_it():
    torch.manual_seed(1)
    mixer = BlockMixers([(0, 1, 2, 3)], 4, 5, "within_blocks", blocks=[(0, 1)])
    q = torch.randn(512, 4, requires_grad=True)
    mixer(q, torch.randn(512, 5)).sum().backward()
    assert (q.grad[:, 2:] >= 0).all()  # agents 2 and 3 reach block (0, 1) only through kappa hops
    assert (q.grad[:, :2] < 0).any()


def first_update(**options):
    run = build_run(small(alg="locfacmac", **options))
    actor = AgentActor(run.learner.policy, run.learner.inputs)
    actor.reset(run.env.num_envs)
    run.buffer.insert(collect_episodes(run.env, lambda obs, s, t: actor(obs, 0.5, run.generator)))
    return run.learner.update(run.buffer.sample(4, run.generator), run.generator)


@pytest.mark.parametrize(("partition", "same_as"), [("groups", False), ("singletons", True)])
def test_a_learner_signing_within_blocks_learns_as_the_mixer_its_partition_calls_for(partition, same_as):
    within = first_update(monotonic_mixer="outside_blocks", partition=partition, kappa=1)
    assert within == first_update(monotonic_mixer=same_as, partition=partition, kappa=1)


def test_the_non_monotonic_mixer_is_for_the_actor_critic_learner_only():
    run = build_run(small(alg="locfacmac", monotonic_mixer=False))
    assert run.learner.mixer.kind == "nonmonotonic"
    with pytest.raises(InvalidInput, match="needs a monotonic mixer; monotonic_mixer=false is for facmac"):
        small(alg="qmix", monotonic_mixer=False)
    assert (
        build_run(small(alg="locfacmac", monotonic_mixer="outside_blocks")).learner.mixer.kind
        == "within_blocks"
    )
    with pytest.raises(InvalidInput, match='monotonic_mixer="outside_blocks" is for facmac'):
        small(alg="lomaq", monotonic_mixer="outside_blocks")
    with pytest.raises(InvalidInput, match='monotonic_mixer must be true, false or "outside_blocks", got 1'):
        small(alg="locfacmac", monotonic_mixer=1)
    with pytest.raises(InvalidInput, match=r"optimistic_weight must be in \(0, 1\]"):
        small(alg="qmix", optimistic_weight=0)


def test_delayed_policy_updates_step_the_actors_and_their_targets_on_every_second_update_only():
    run = build_run(small(alg="locfacmac", policy_delay=2))
    learner = run.learner
    actor = AgentActor(learner.policy, learner.inputs)
    actor.reset(run.env.num_envs)
    run.buffer.insert(collect_episodes(run.env, lambda obs, s, t: actor(obs, 0.5, run.generator)))
    nets = {
        "actor": learner.policy,
        "target actor": learner.actors.targets["policy"],
        "critic": learner.critic,
    }
    moved = []
    for _ in range(4):
        before = {name: [p.detach().clone() for p in net.parameters()] for name, net in nets.items()}
        losses = learner.update(run.buffer.sample(4, run.generator), run.generator)
        changed = {
            name for name, net in nets.items()
            if any(not torch.equal(b, p) for b, p in zip(before[name], net.parameters()))
        }  # fmt: skip
        moved.append((changed, "actor_loss" in losses))
    assert moved == [({"critic"}, False), (set(nets), True)] * 2
    with pytest.raises(InvalidInput, match="policy_delay must be a positive integer, got 0"):
        small(alg="locfacmac", policy_delay=0)


@pytest.mark.parametrize("alg", ["lomaq", "locfacmac"])
def test_every_option_together_trains(alg):
    options = dict(time_input="fraction_onehot", optimistic_weight=0.3)
    if alg == "locfacmac":
        options["monotonic_mixer"] = False
    run = build_run(small(alg=alg, **options))
    actor = AgentActor(run.learner.policy, run.learner.inputs)
    actor.reset(run.env.num_envs)
    run.buffer.insert(collect_episodes(run.env, lambda obs, s, t: actor(obs, 0.5, run.generator)))
    losses = run.learner.update(run.buffer.sample(4, run.generator), run.generator)
    assert all(torch.isfinite(torch.tensor(v)) for v in losses.values())


def test_block_exploration_draws_who_explores_once_per_block():
    block_of = torch.tensor([0, 0, 1, 1, 1])
    u, random = exploration_draws((500, 5), 3, torch.Generator().manual_seed(0), block_of=block_of)
    assert u.shape == random.shape == (500, 5)
    assert torch.equal(u[:, 0], u[:, 1]) and torch.equal(u[:, 2], u[:, 4]) and torch.equal(u[:, 3], u[:, 4])
    assert not torch.equal(u[:, 0], u[:, 2])  # blocks draw apart
    assert not torch.equal(random[:, 0], random[:, 1])  # members still draw their own actions
    alone, _ = exploration_draws((500, 5), 3, torch.Generator().manual_seed(0))
    assert not torch.equal(alone[:, 0], alone[:, 1])


@pytest.mark.parametrize(
    ("exploration", "both"), [("agent", (0.5 * 2 / 3) ** 2), ("block", 0.5 * (2 / 3) ** 2)]
)
def test_a_blocks_members_deviate_together_as_often_as_exploration_says(exploration, both):
    # a net whose greedy action is always 0, so any other action is an exploring one
    spec = InputSpec(obs_dim=2, n_agents=4, n_actions=3, episode_limit=10_000)
    net = FeedForwardAgents(4, spec.dim, 3)
    with torch.no_grad():
        net.head.weight.zero_()
        net.head.bias.copy_(torch.tensor([[10.0, 0.0, 0.0]]))
    block_of = torch.tensor([0, 0, 1, 1]) if exploration == "block" else None
    actor, generator = AgentActor(net, spec, block_of=block_of), torch.Generator().manual_seed(1)
    actor.reset(64)
    deviate = torch.cat([actor(torch.zeros(64, 4, 2), 0.5, generator) != 0 for _ in range(200)])
    together = (deviate[:, 0] & deviate[:, 1]).float().mean().item()
    assert together == pytest.approx(both, abs=0.01)  # 12,800 draws: a standard error of 0.004
    assert deviate.float().mean().item() == pytest.approx(0.5 * 2 / 3, abs=0.01)


def test_training_explores_by_the_blocks_of_its_partition_where_asked():
    run = build_run(small(alg="lomaq", exploration="block"))
    assert training_actor(run).block_of.tolist() == [0, 0, 1, 1, 1]
    assert training_actor(build_run(small(alg="lomaq", exploration="agent"))).block_of is None
    with pytest.raises(InvalidInput, match="exploration must be one of agent, block, got 'team'"):
        small(alg="lomaq", exploration="team")
    with pytest.raises(InvalidInput, match="has continuous actions, explored by Gaussian noise"):
        resolve_train_config(
            {"env": "multi_cartpole", "env_args": {"actions": "continuous"}, "exploration": "block"}
        )
