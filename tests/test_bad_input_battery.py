"""A battery of bad input across every command: each is one line on stderr, exit code 2, no
traceback and nothing written.  Inputs that need a file get one from ``inputs/``."""

import json

import numpy as np
import pytest

from studies.cli import main

H = ["--env", "hallway", "--env-arg", "groups=[[0,1],[2,3]]", "--env-arg", "chain_length=2"]
T = ["train", *H, "--out", "run"]
D = ["discover", *H, "--out", "disc"]
P = ["partition", "--out", "parts"]
S = ["study", "--out", "s"]

TINY = "pettingzoo/tests.fixtures.tiny_parallel"

CASES = [
    # envs
    (["envs", "step", "--env", "nope"], "unknown environment 'nope'; built in are hallway"),
    # envs that are not built in: bad names, wrong types, spaces the adapters cannot take
    (["envs", "step", "--env", "no_such_module_xyz:make"], "no module named 'no_such_module_xyz'"),
    (["envs", "step", "--env", "tests.fixtures.tiny_parallel:missing"], "has no 'missing'"),
    (
        ["envs", "step", "--env", "tests.fixtures.tiny_parallel:TinyParallel"],
        "unexpected keyword argument 'num_envs'",
    ),
    (["envs", "step", "--env", "tests.fixtures.tiny_parallel:not_an_env"], "returned a int, not a locfacmac"),
    (["envs", "step", "--env", "tests.fixtures.tiny_parallel:"], "expected package.module:factory"),
    (
        ["envs", "step", "--env", "pettingzoo/no_such_module_xyz.env_v0"],
        "no module named 'no_such_module_xyz'",
    ),
    (["envs", "step", "--env", "pettingzoo/json"], "module 'json' has no parallel_env factory"),
    (
        ["envs", "step", "--env", TINY, "--env-arg", 'actions="unbounded"'],
        "agent 'a' has an unbounded Box action; continuous actions are shares",
    ),
    (
        ["envs", "step", "--env", TINY, "--env-arg", 'actions="mixed"'],
        "this adapter takes Discrete actions for every agent, or a Box for every agent",
    ),
    (["envs", "step", "--env", TINY, "--env-arg", "colour=3"], "cannot be built with {'colour': 3}"),
    (
        ["envs", "step", "--env", TINY, "--env-arg", "episode_limit=0"],
        "episode_limit must be a positive integer",
    ),
    (["envs", "step", "--env", "vmas/no_such_scenario"], "VMAS has no scenario 'no_such_scenario'"),
    (["envs", "step", "--env", "vmas/balance"], "one shared reward and has no local one"),
    (
        ["envs", "step", "--env", "vmas/navigation", "--env-arg", "n_agent=3"],
        "{'n_agent': 3} passed but not used",
    ),
    (
        ["envs", "step", "--env", "vmas/navigation", "--env-arg", 'rewards="mine"'],
        "rewards must be one of local",
    ),
    (["envs", "graph", "--env", "vmas/navigation"], "vmas/navigation has no known dependency graph"),
    (
        [
            "envs",
            "step",
            "--env",
            "vmas/navigation",
            "--env-arg",
            'actions="continuous"',
            "--env-arg",
            "continuous_actions=false",
        ],
        "continuous_actions must be true or false and agree with actions='continuous'",
    ),
    (
        ["envs", "render", "--env", TINY, "--env-arg", "render_mode=null", "--out", "x.gif"],
        "not built with render_mode",
    ),
    ([*T[:1], "--env", "vmas/navigation", "--kappa", "1", "--out", "run"], "has no known dependency graph"),
    (["envs", "step", "--env", "bcn", "--env-arg", "rows=0"], "bcn: rows must be a positive integer"),
    # continuous actions: what the value learners and the pair critics cannot take
    (["envs", "step", "--env", "bcn", "--env-arg", 'actions="wavy"'], "bcn: actions must be one of discrete"),
    (
        [
            "train",
            "--env",
            "multi_cartpole",
            "--env-arg",
            'actions="continuous"',
            "--alg",
            "qmix",
            "--out",
            "run",
        ],
        "qmix takes the argmax over a finite set of actions, but multi_cartpole here has continuous",
    ),
    (
        [
            "discover",
            "--env",
            "bcn",
            "--env-arg",
            'actions="continuous"',
            "--set",
            "epsilon_finish=0.05",
            "--out",
            "disc",
        ],
        "where the pair critics value uniform play only: set pair_policy=uniform and epsilon_finish=1",
    ),
    (
        [
            "discover",
            "--env",
            "bcn",
            "--env-arg",
            'actions="continuous"',
            "--mode",
            "rollout",
            "--set",
            "action_samples=0",
            "--out",
            "disc",
        ],
        "action_samples must be a positive integer",
    ),
    (
        [*S, "--preset", "multi_cartpole-continuous", "--set", 'algorithms=["locfacmac", "qmix"]'],
        "study env carts-6-continuous: qmix takes the argmax over a finite set of actions",
    ),
    (
        [
            *S,
            "--preset",
            "multi_cartpole-continuous",
            "--set",
            'discovery.set={"mode": "batched", "pair_policy": "greedy"}',
        ],
        "where the pair critics value uniform play only: set pair_policy=uniform",
    ),  # fmt: skip
    (["envs", "step", "--env", "bcn", "--env-arg", "rows=2.5"], "bcn: rows must be a positive integer"),
    (["envs", "step", "--env", "bcn", "--env-arg", "overlap=2"], "overlap must be smaller than region_size"),
    (["envs", "step", "--env", "bcn", "--env-arg", "=3"], "expects KEY=VALUE"),
    (["envs", "step", "--env", "bcn", "--steps", "0"], "--steps must be positive"),
    (
        ["envs", "step", "--env", "hallway", "--env-arg", "groups=[[0,1],[3]]", "--env-arg", "n_agents=4"],
        "groups miss agents [2]",
    ),
    (
        ["envs", "step", "--env", "hallway", "--env-arg", "groups=[[0,1],[3]]"],
        "groups name agents [3] outside",
    ),
    (
        ["envs", "step", "--env", "hallway", "--env-arg", "groups=[[0,1],[]]"],
        "groups contains an empty group",
    ),
    (
        ["envs", "step", "--env", "hallway", "--env-arg", "chain_length=[1,2]"],
        "chain_length must be one integer",
    ),
    (
        ["envs", "step", "--env", "multi_cartpole", "--env-arg", "spring_k=-1"],
        "spring_k must be a non-negative",
    ),
    (["envs", "render", "--env", "bcn", "--out", "a.gif", "--frames", "0"], "--frames must be positive"),
    (["envs", "render", "--env", "bcn", "--out", "a.gif", "--fps", "inf"], "--fps must be a positive number"),
    (["envs", "render", "--out", "a.gif"], "give --env"),
    (["envs", "render", "--checkpoint", "inputs/none.pt", "--out", "a.gif"], "no such checkpoint file"),
    (["envs", "render", "--checkpoint", "inputs/text.pt", "--out", "a.gif"], "not a readable checkpoint"),
    (["envs", "graph", "--env", "bcn", "--out", "inputs"], "is a folder, not a file"),
    (["envs", "reference", "--env", "bcn", "--episodes", "0"], "--episodes must be positive"),
    (["envs", "reference", "--env", "nope"], "unknown environment 'nope'"),
    # train
    (["train", "--out", "run"], "give --env"),
    ([*T, "--alg", "dqn"], "unknown algorithm 'dqn'"),
    ([*T, "--alg", "qmix", "--partition", "groups"], "qmix always uses the partition 'single'"),
    ([*T, "--alg", "iql", "--kappa", "2"], "iql always uses kappa 0"),
    ([*T, "--kappa", "-1"], "kappa must be a non-negative integer"),
    ([*T, "--steps", "0"], "steps must be a positive integer"),
    ([*T, "--partition", "[[0,1],[1,2,3]]"], "agents [1] are in more than one block"),
    ([*T, "--partition", "[[0,1],[2]]"], "partition misses agents [3]"),
    ([*T, "--partition", "blocks"], "expected one of single, singletons, groups, true"),
    ([*T, "--partition", "inputs/none.json"], "no such file"),
    ([*T, "--partition", "inputs/bad.json"], "malformed JSON"),
    ([*T, "--partition", "inputs/parts.json#9"], "holds candidates 0..0"),
    ([*T, "--graph", "inputs/none.graphml"], "no such graph file"),
    ([*T, "--graph", "inputs/g.txt"], "unknown graph format '.txt'"),
    ([*T, "--graph", "inputs/wrong_nodes.csv"], "graph nodes must be the agents 0..3"),
    ([*T, "--set", "gamma=2"], "gamma must be a number in [0, 1]"),
    ([*T, "--set", "gamma=nan"], "gamma must be a number in [0, 1]"),
    ([*T, "--set", "nope=1"], "unknown setting 'nope'"),
    ([*T, "--set", "lr"], "expects KEY=VALUE"),
    ([*T, "--set", "optimiser=sgd"], "optimiser must be one of adam, rmsprop"),
    ([*T, "--set", "exploration=team"], "exploration must be one of agent, block, got 'team'"),
    ([*T, "--set", "target_update_rate=0"], "target_update_rate must be above 0"),
    ([*T, "--set", "share_params=1"], "share_params must be true or false"),
    ([*T, "--set", "time_input=clock"], "time_input must be one of none, fraction, onehot"),
    ([*T, "--set", "mixer_reads=global"], "mixer_reads must be one of state, neighbourhood, got 'global'"),
    ([*T, "--set", "profile=fast"], "profile must be one of recipe, tuned, paper, got 'fast'"),
    ([*T, "--set", "agent_net=lstm"], "agent_net must be gru or mlp"),
    ([*T, "--set", "chunk_len=-1"], "chunk_len must be a non-negative integer"),
    (
        [*T, "--set", "profile=paper", "--set", "burn_in=4"],
        "burn_in warms up pieces of episodes; it needs chunk_len above 0",
    ),
    ([*T, "--set", "device=tpu"], "device must be cpu, cuda or cuda:N"),
    ([*T, "--set", "threads=0"], "threads must be a positive integer"),
    ([*T, "--set", "env_args=3"], "env_args must be a mapping"),
    ([*T, "--config", "inputs/none.yaml"], "cannot read"),
    ([*T, "--config", "inputs/bad.yaml"], "not valid YAML"),
    ([*T, "--config", "inputs/list.yaml"], "expected a mapping of config fields"),
    ([*T, "--config", "inputs"], "is a folder, not a YAML file"),
    # discover
    ([*D, "--threshold", "half"], "expected a number, quantile:Q"),
    ([*D, "--threshold", "quantile:2"], "expected a number, quantile:Q"),
    ([*D, "--symmetrise", "sum"], "--symmetrise must be one of max, mean, min"),
    ([*D, "--mode", "rollout", "--steps", "10"], "do not apply to --mode rollout"),
    ([*D, "--set", "rollout_states=0"], "rollout_states must be a positive integer"),
    ([*D, "--set", "normalise=col"], "normalise must be one of none, row"),
    ([*D, "--set", "reward_reserve=1"], "reward_reserve must be a share in [0, 1)"),
    ([*D, "--steps", "-5"], "steps must be a positive integer"),
    ([*D, "--set", "device=gpu"], "device must be cpu, cuda or cuda:N"),
    ([*D, "--set", "env_args=[1]"], "discover: env_args must be a mapping"),
    ([*D, "--set", "seed=1.5"], "discover: seed must be an integer"),
    # partition
    ([*P, "--xi", "inputs/none.npy"], "no such file"),
    ([*P, "--xi", "inputs/nan.npy"], "xi holds NaN or infinite values"),
    ([*P, "--xi", "inputs/negative.npy"], "xi must be non-negative"),
    ([*P, "--xi", "inputs/rect.npy"], "must be square"),
    ([*P, "--xi", "inputs/xi.txt"], "a matrix file is .npy or .csv"),
    ([*P, "--xi", "inputs/xi4.npy", "--kappa", "-2"], "kappa must be a non-negative integer"),
    ([*P, "--xi", "inputs/xi4.npy", "--k-range", "a-b"], "--k-range expects LOW-HIGH"),
    ([*P, "--xi", "inputs/xi4.npy", "--k-range", "1"], "splits 4 agents into 2 to 3 blocks"),
    ([*P, "--xi", "inputs/xi4.npy", "--methods", "kmeans"], "unknown partition method 'kmeans'"),
    ([*P, "--xi", "inputs/xi4.npy", "--max-block-size", "0"], "max_block_size must be at least 1"),
    ([*P, "--xi", "inputs/xi4.npy", "--top", "0"], "--top must be positive"),
    ([*P, "--from", "inputs"], "no such file"),
    ([*P, "--graph", "inputs/bad.graphml"], "cannot read graph"),
    # evaluate
    (["evaluate", "--checkpoint", "inputs/none.pt"], "no such checkpoint file"),
    (["evaluate", "--checkpoint", "inputs/text.pt"], "not a readable checkpoint"),
    (["evaluate", "--checkpoint", "inputs/other.pt"], "not a locfacmac checkpoint"),
    (["evaluate", "--checkpoint", "inputs"], "is a folder, not a checkpoint file"),
    (["evaluate", "--checkpoint", "inputs/none.pt", "--episodes", "0"], "--episodes must be positive"),
    # study
    ([*S], "one of the arguments --preset --config is required"),
    ([*S, "--preset", "nope"], "unknown preset 'nope'"),
    ([*S, "--config", "inputs/none.yaml"], "cannot read"),
    ([*S, "--config", "inputs/list.yaml"], "expected a mapping of study fields"),
    ([*S, "--preset", "quick", "--set", "seeds=[0,0]"], "seeds must be distinct"),
    ([*S, "--preset", "quick", "--set", "seeds=[-1]"], "seeds must be integers >= 0"),
    ([*S, "--preset", "quick", "--set", "kappas=[]"], "kappas must be integers >= 0"),
    ([*S, "--preset", "quick", "--set", "steps=0"], "steps must be a positive integer"),
    ([*S, "--preset", "quick", "--set", "algorithms=[]"], "algorithms is empty"),
    ([*S, "--preset", "quick", "--set", "envs=[]"], "envs is empty"),
    (
        [*S, "--preset", "quick", "--set", "envs=[3]"],
        "preset quick env: expected a mapping of settings, got 3",
    ),
    ([*S, "--preset", "quick", "--set", "train.env=bcn"], "train.env is set per cell by the study"),
    ([*S, "--preset", "quick", "--set", "train.nope=1"], "unknown train setting 'nope'"),
    ([*S, "--preset", "quick", "--set", "partitions.top=-1"], "top must be a count >= 0"),
    ([*S, "--preset", "quick", "--set", "partitions.graph=mine"], "graph must be one of discovered, true"),
    ([*S, "--preset", "quick", "--set", "partitions.fixed=[{}]"], "a partition of your own is"),
    ([*S, "--preset", "quick", "--set", "discovery.steps=0"], "steps must be a positive integer"),
    ([*S, "--preset", "quick", "--set", "discovery.enabled=2"], "enabled must be true or false"),
    ([*S, "--preset", "quick", "--set", "evaluation.episodes=0"], "episodes must be a positive integer"),
    ([*S, "--preset", "quick", "--set", "a.b.c=1"], "a dotted setting is SECTION.FIELD"),
    ([*S, "--preset", "quick", "--workers", "0"], "--workers must be positive"),
    ([*S, "--preset", "quick", "--set", "discovery.set=5"], "study discovery: set must be a mapping"),
    ([*S, "--preset", "quick", "--set", 'discovery.set={"bogus": 1}'], "discover: unknown setting 'bogus'"),
    (
        [*S, "--preset", "quick", "--set", 'partitions.methods=["kmeans"]'],
        "unknown partition method 'kmeans'",
    ),
    ([*S, "--preset", "quick", "--set", 'evaluation.seed="a"'], "evaluation: seed must be an integer"),
    ([*S, "--preset", "quick", "--set", "name=5"], "study: name must be a label"),
    (["envs", "step", "--env", "bcn", "--num-envs", "100000000000"], "not enough memory for what was asked"),
    ([*S, "--preset", "quick", "--backend", "slurm"], "--backend must be one of local, ray"),
    ([*S, "--preset", "quick", "--copy-report", "inputs/bad.yaml"], "exists and is not a folder"),
    # the parser itself
    (["train", "--steps", "many"], "invalid int value"),
    (["nope"], "invalid choice"),
    ([], "the following arguments are required"),
]


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    inputs = tmp_path / "inputs"
    inputs.mkdir()
    (inputs / "bad.json").write_text("{not json")
    (inputs / "parts.json").write_text(
        json.dumps({"n_agents": 4, "candidates": [{"blocks": [[0, 1], [2, 3]]}]})
    )
    (inputs / "g.txt").write_text("0 1\n")
    (inputs / "wrong_nodes.csv").write_text("source,target\n1,2\n3,4\n")
    (inputs / "bad.graphml").write_text("<graphml")
    (inputs / "bad.yaml").write_text("a: [1, 2\n")
    (inputs / "list.yaml").write_text("- 1\n- 2\n")
    (inputs / "text.pt").write_text("not a checkpoint")
    import torch

    torch.save({"weights": torch.zeros(2)}, inputs / "other.pt")
    np.save(inputs / "nan.npy", np.array([[0, np.nan], [1, 0]]))
    np.save(inputs / "negative.npy", np.array([[0, -1.0], [1, 0]]))
    np.save(inputs / "rect.npy", np.zeros((2, 3)))
    np.save(inputs / "xi4.npy", np.ones((4, 4)) - np.eye(4))
    (inputs / "xi.txt").write_text("0")
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize(("argv", "message"), CASES, ids=lambda v: str(v)[:60])
def test_bad_input_is_one_line_exit_2_and_nothing_written(workdir, capsys, argv, message):
    before = sorted(p.relative_to(workdir) for p in workdir.rglob("*"))
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert message in err, err
    assert sorted(p.relative_to(workdir) for p in workdir.rglob("*")) == before, "something was written"
