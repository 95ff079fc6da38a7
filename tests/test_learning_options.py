"""The learners' options beyond the paper: time inputs, optimistic TD weighting and the
actor-critic's non-monotonic mixer."""

import pytest
import torch

from groundwork.errors import InvalidInput
from locfacmac.acting import AgentActor
from locfacmac.buffer import collect_episodes
from locfacmac.learners.common import block_td_loss
from locfacmac.learners.inputs import InputSpec
from locfacmac.mixer import BlockMixers
from locfacmac.train_config import resolve_train_config
from locfacmac.training import build_run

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


def test_the_non_monotonic_mixer_is_for_the_actor_critic_learner_only():
    run = build_run(small(alg="locfacmac", monotonic_mixer=False))
    assert run.learner.mixer.kind == "nonmonotonic"
    with pytest.raises(InvalidInput, match="needs a monotonic mixer; monotonic_mixer=false is for facmac"):
        small(alg="qmix", monotonic_mixer=False)
    with pytest.raises(InvalidInput, match=r"optimistic_weight must be in \(0, 1\]"):
        small(alg="qmix", optimistic_weight=0)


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
