"""Partition and graph specs: parsed once from what a user writes, resolved against an env's
agents, and written back to a form that parses to the same spec."""

import dataclasses
import json

import networkx as nx
import pytest

from locfacmac.learners import build_learner
from locfacmac.learners.actor_critic import ActorCriticConfig
from locfacmac.learners.value import ValueConfig
from locfacmac.train_config import TrainConfig, resolve_train_config, train_config_from_dict
from locfacmac.training import build_run
from partitioning import Partition, PartitionError
from partitioning.partitions_file import read_partitions
from partitioning.spec import GraphSpec, PartitionSpec

GROUPS = ((0, 1), (2, 3, 4))


def resolve(spec, n=5):
    return PartitionSpec.parse(spec).resolve(n, GROUPS, lambda: nx.path_graph(n), "test env")


@pytest.mark.parametrize(
    ("written", "blocks"),
    [
        ("single", [[0, 1, 2, 3, 4]]),
        ("singletons", [[0], [1], [2], [3], [4]]),
        ("groups", [[0, 1], [2, 3, 4]]),
        ("true", [[0, 1, 2, 3, 4]]),  # the path graph is connected
        ("[[0, 2], [1, 3, 4]]", [[0, 2], [1, 3, 4]]),
        ([[4, 3], [0, 1, 2]], [[0, 1, 2], [3, 4]]),
        ({"n_agents": 5, "blocks": [[0], [1, 2, 3, 4]]}, [[0], [1, 2, 3, 4]]),
        (True, [[0, 1, 2, 3, 4]]),  # --set partition=true arrives as JSON true: the word "true"
    ],
)
def test_every_written_form_parses_resolves_and_round_trips(written, blocks):
    spec = PartitionSpec.parse(written)
    assert resolve(spec) == Partition(blocks, 5)
    assert PartitionSpec.parse(spec.to_plain()) == spec


def test_files_and_candidates_of_a_partitions_json(tmp_path):
    (tmp_path / "p.json").write_text(json.dumps({"blocks": [[0, 1], [2, 3, 4]]}))
    parts = tmp_path / "partitions.json"
    parts.write_text(
        json.dumps(
            {
                "n_agents": 5,
                "kappa": 1,
                "candidates": [{"blocks": [[0, 1, 2, 3, 4]]}, {"blocks": [[0], [1, 2, 3, 4]]}],
            }
        )
    )
    assert resolve(str(tmp_path / "p.json")) == Partition(GROUPS, 5)
    assert resolve(f"{parts}#1") == Partition([[0], [1, 2, 3, 4]], 5)
    assert resolve(str(parts)) == Partition.single(5)  # candidate 0, the best
    assert read_partitions(parts) == [Partition.single(5), Partition([[0], [1, 2, 3, 4]], 5)]
    with pytest.raises(PartitionError, match=r"holds candidates 0\.\.1"):
        resolve(f"{parts}#2")
    with pytest.raises(PartitionError, match="is over 5 agents; the env has 6"):
        resolve(f"{parts}#0", n=6)


@pytest.mark.parametrize(
    ("written", "message"),
    [
        ("nonsuch", "expected one of single, singletons, groups, true, a .json file or file.json#N"),
        ("p.json#x", "#N must be a candidate number"),
        ("[[0, 1], [1, 2, 3, 4]]", r"agents \[1\] are in more than one block"),
        ("[[0, 1]", "malformed"),
        ("", "a SPEC string or a list of blocks"),
    ],
)
def test_bad_specs_name_what_is_wrong(written, message):
    with pytest.raises(PartitionError, match=message):
        resolve(written)


def test_groups_needs_reward_groups():
    with pytest.raises(PartitionError, match="test env has no reward groups"):
        PartitionSpec.named("groups").resolve(3, None, nx.empty_graph, "test env")


def test_graph_specs():
    truth = nx.complete_graph(4)
    assert GraphSpec.parse(None).resolve(4, lambda: truth) is truth
    given = GraphSpec.of(nx.path_graph(4))
    assert GraphSpec.parse(given.to_plain()) == given
    assert sorted(given.resolve(4, lambda: truth).edges) == [(0, 1), (1, 2), (2, 3)]
    assert sorted(GraphSpec.parse("[[0, 3]]").resolve(4, lambda: truth).edges) == [(0, 3)]
    with pytest.raises(PartitionError, match=r"expected agents 0\.\.2"):
        GraphSpec.parse([[0, 3]]).resolve(3, lambda: truth)


def test_a_resolved_config_holds_no_unfilled_field_and_reads_back_from_its_plain_form():
    config = resolve_train_config(
        {"env": "bcn", "alg": "lomaq", "partition": "[[0, 1, 2], [3, 4, 5], [6, 7, 8]]"}
    )
    assert all(getattr(config, f.name) is not None for f in dataclasses.fields(TrainConfig))
    # bcn's tuned batch, the value learner's target rate, the default kappa
    assert (config.batch_size, config.target_update_rate, config.kappa) == (64, 0.01, 1)
    assert train_config_from_dict(config.to_dict(), "test") == config
    json.dumps(config.to_dict())  # the plain form is plain


def test_each_learner_gets_only_the_fields_it_reads():
    assert "actor_lr" not in {f.name for f in dataclasses.fields(ValueConfig)}
    assert {"actor_lr", "gumbel_temperature"} <= {f.name for f in dataclasses.fields(ActorCriticConfig)}
    small = {
        "env": "hallway",
        "env_args": {"groups": [[0, 1], [2, 3]]},
        "test_episodes": 2,
        "num_envs": 2,
        "buffer_episodes": 4,
        "profile": "tuned",  # where the actor-critic's mixers are signed
    }
    for alg, kind, mixer in (("qmix", ValueConfig, "qmix"), ("locfacmac", ActorCriticConfig, "nonmonotonic")):
        run = build_run(resolve_train_config({**small, "alg": alg}))
        learner = build_learner(run.task, run.config)
        assert type(learner.config) is kind and learner.config.mixer == mixer
