"""Envs that are not built in: each adapter step for step against its own library, and
VMAS, PettingZoo and a user's own VecEnv by name through discover, partition, train and
evaluate, on the command line as a user would run them."""

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from groundwork.errors import InvalidInput
from locfacmac.envs import env_spec, make_env
from locfacmac.envs.adapting import draw_seeds
from locfacmac.envs.external import external_spec
from locfacmac.learners import learner_kind
from locfacmac.train_config import resolve_train_config
from studies.cli import main

ROOT = Path(__file__).resolve().parents[1]
TINY = "pettingzoo/tests.fixtures.tiny_parallel"
LOCFAC = Path(sys.executable).with_name("locfac")


def locfac(*args, cwd, extra_path=()):
    """``locfac`` itself (the console script: the current directory is not on its path)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), *map(str, extra_path)])}
    result = subprocess.run([str(LOCFAC), *map(str, args)], cwd=cwd, env=env, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return result.stdout


def seeded(seed):
    return torch.Generator().manual_seed(seed)


def test_the_pettingzoo_adapter_steps_as_the_parallel_env_does():
    from tests.fixtures.tiny_parallel import TinyParallel

    B = 3
    env = make_env(TINY, num_envs=B, seed=5, autoreset_mode="disabled")
    assert (env.n_agents, env.n_actions, env.obs_dim, env.state_dim, env.episode_limit) == (3, 3, 3, 4, 6)
    seeds = seeded(5)
    raw = [TinyParallel() for _ in range(B)]
    for episode in range(2):
        obs, state = env.reset() if episode else (env.observe(), env.global_state())
        first = [r.reset(seed=s)[0] for r, s in zip(raw, draw_seeds(seeds, B))]
        for i in range(B):
            assert obs[i, 0].tolist() == [*first[i]["a"], 0.0]  # a's 2 numbers, padded to 3
            assert obs[i, 1].tolist() == first[i]["b"].tolist()
            assert state[i].tolist() == raw[i].state().tolist()
        actions = torch.randint(0, 3, (6, B, 3), generator=seeded(episode))
        for t in range(6):
            obs, state, rewards, terminated, truncated, _ = env.step(actions[t])
            for i in range(B):
                step = {a: int(actions[t, i, j]) for j, a in enumerate("abc") if a in raw[i].agents}
                o, r, _, _, _ = raw[i].step(step)
                assert rewards[i].tolist() == [r.get(a, 0.0) for a in "abc"]
                for j, a in enumerate("abc"):  # an agent gone before this step sees zeros
                    expected = [*o[a].tolist(), 0.0][:3] if a in o else [0.0] * 3
                    assert obs[i, j].tolist() == expected
                assert bool(truncated[i]) == (not raw[i].agents)
            assert env.present[:, 2].tolist() == [t + 1 < 3] * B  # c left after 3 steps, masked since
            assert not terminated.any()


def test_the_pettingzoo_adapter_matches_mpe2_simple_spread():
    mpe2 = pytest.importorskip("mpe2.simple_spread_v4")
    B, settings = 2, {"N": 3, "max_cycles": 25, "local_ratio": 0.5}
    env = make_env(
        "pettingzoo/mpe2.simple_spread_v4", num_envs=B, seed=0, autoreset_mode="disabled", **settings
    )
    raw = [mpe2.parallel_env(**settings) for _ in range(B)]
    names = raw[0].possible_agents
    first = [r.reset(seed=s)[0] for r, s in zip(raw, draw_seeds(seeded(0), B))]
    assert np.allclose(env.observe()[:, 0].numpy(), [f[names[0]] for f in first])
    actions = torch.randint(0, 5, (25, B, 3), generator=seeded(1))
    for t in range(25):
        obs, state, rewards, terminated, truncated, _ = env.step(actions[t])
        for i in range(B):
            o, r, _, cut, _ = raw[i].step({a: int(actions[t, i, j]) for j, a in enumerate(names)})
            assert np.allclose(obs[i].numpy(), [o[a] for a in names])
            assert np.allclose(rewards[i].numpy(), [r[a] for a in names])
            assert np.allclose(state[i].numpy(), raw[i].state())
            assert bool(truncated[i]) == all(cut.values()) == (t == 24)
    assert env.render_frame(0).shape[2] == 3
    plain = make_env("pettingzoo/mpe2.simple_spread_v4", num_envs=B, seed=0, state="observations", **settings)
    assert torch.equal(plain.global_state(), plain.observe().reshape(B, -1))  # no state() asked for


def test_the_pettingzoo_adapter_takes_box_actions_as_shares_of_each_range():
    env = make_env(TINY, num_envs=2, seed=0, autoreset_mode="disabled", actions="box")
    assert (env.continuous, env.n_actions, env.action_text()) == (
        True,
        0,
        "continuous, 2 per agent in [-1, 1]",
    )
    # a's first number in [0, 4]: shares -1, 0 and 0.5 are 0, 2 and 3; a share of 3 is clipped to 4
    shares = torch.tensor([[[-1.0, 1.0], [0.0, 0.0], [0.5, -1.0]], [[3.0, 0.0], [1.0, 0.0], [-1.0, 0.0]]])
    obs, _, rewards, *_ = env.step(shares)
    assert obs[:, 0, :2].tolist() == [[0.0, 1.0], [4.0, 5.0]]  # a's level and level + 1
    assert obs[:, 1].tolist() == [[2.0, 3.0, 4.0], [4.0, 5.0, 6.0]]
    assert rewards.tolist() == [[-2.0, -1.0, -3.0], [0.0, -4.0, -4.0]]  # minus |first - next's first|


def test_pettingzoo_box_actions_step_as_mpe2_does_and_train(tmp_path):
    mpe2 = pytest.importorskip("mpe2.simple_spread_v4")
    B, settings = 2, {"N": 3, "max_cycles": 10, "continuous_actions": True}
    env = make_env(
        "pettingzoo/mpe2.simple_spread_v4", num_envs=B, seed=0, autoreset_mode="disabled", **settings
    )
    raw = [mpe2.parallel_env(**settings) for _ in range(B)]
    names = raw[0].possible_agents
    [r.reset(seed=s) for r, s in zip(raw, draw_seeds(seeded(0), B))]
    assert env.action_dim == 5  # no-op and four pushes, each in [0, 1]
    shares = torch.rand(10, B, 3, 5, generator=seeded(1)) * 2 - 1
    for t in range(10):
        obs, _, rewards, *_ = env.step(shares[t])
        for i in range(B):
            given = {a: (shares[t, i, j].numpy() + 1) / 2 for j, a in enumerate(names)}
            o, r, *_ = raw[i].step(given)
            assert np.allclose(obs[i].numpy(), [o[a] for a in names], atol=1e-6)
            assert np.allclose(rewards[i].numpy(), [r[a] for a in names], atol=1e-6)
    args = ["--env", "pettingzoo/mpe2.simple_spread_v4", "--env-arg", "N=2", "--env-arg", "max_cycles=10"]
    args += ["--env-arg", "continuous_actions=true"]
    locfac("train", *args, "--alg", "facmac", "--steps", "300", "--quiet", "--out", "run", cwd=tmp_path)
    said = locfac("evaluate", "--checkpoint", "run/final.pt", "--episodes", "2", cwd=tmp_path)
    assert said.startswith("greedy return over 2 episodes"), said


@pytest.mark.parametrize("kind", ["discrete", "continuous"])
def test_the_vmas_adapter_steps_as_raw_vmas_does(kind):
    vmas = pytest.importorskip("vmas")
    B, T = 16, 30
    env = make_env("vmas/navigation", num_envs=B, seed=1, autoreset_mode="disabled", n_agents=3, actions=kind)
    if kind == "continuous":  # navigation's forces range over [-1, 1]: the shares are the forces
        actions = torch.rand(T, B, 3, 2, generator=seeded(2)) * 2 - 1
    else:
        actions = torch.randint(0, env.n_actions, (T, B, 3), generator=seeded(2))
    ours = [env.observe()]
    for t in range(T):
        obs, state, rewards, terminated, truncated, _ = env.step(actions[t])
        ours.append((obs, rewards, terminated | truncated))
    # VMAS keeps one random state for the whole process: run the raw env after, seeded as
    # the adapter seeds it (from its generator, on each reset)
    raw = vmas.make_env(
        "navigation", B, continuous_actions=kind == "continuous", n_agents=3, shared_rew=False
    )
    raw.seed(draw_seeds(seeded(1), 1)[0])
    first = raw.reset()
    assert torch.allclose(ours[0], torch.stack(first, dim=1))
    ended = torch.zeros(B, dtype=torch.bool)
    for t in range(T):
        obs, rewards, done, _ = raw.step(list(actions[t].transpose(0, 1).contiguous().unbind(0)))
        mine, mine_rewards, mine_done = ours[t + 1]
        live = ~ended
        assert torch.allclose(mine[live], torch.stack(obs, dim=1)[live])
        assert torch.allclose(mine_rewards[live], torch.stack(rewards, dim=1)[live])
        assert torch.equal(mine_done[live], done[live])
        ended |= done
    assert env.continuous == (kind == "continuous")


def test_continuous_vmas_actions_are_shares_of_each_range_and_train(tmp_path):
    pytest.importorskip("vmas")
    # VMAS's own switch says the same as ``actions``; a force of 2 on a [-1, 1] range is clipped
    env = make_env("vmas/navigation", num_envs=4, seed=0, n_agents=3, continuous_actions=True)
    assert env.action_text() == "continuous, 2 per agent in [-1, 1]"
    snap = env.snapshot()
    clipped = env.step(torch.full((4, 3, 2), 2.0))[0]
    env.restore(snap)
    assert torch.equal(clipped, env.step(torch.ones(4, 3, 2))[0])
    # the deterministic learner's defaults, though only VMAS's own setting says continuous
    config = resolve_train_config(
        {"env": "vmas/navigation", "env_args": {"n_agents": 2, "continuous_actions": True}, "alg": "facmac"}
    )
    rate = learner_kind("deterministic").train_defaults["target_update_rate"]
    assert (
        config.target_update_rate == rate != learner_kind("actor_critic").train_defaults["target_update_rate"]
    )
    args = ["--env", "vmas/navigation", "--env-arg", "n_agents=2", "--env-arg", "max_steps=10"]
    args += ["--env-arg", 'actions="continuous"']
    locfac("train", *args, "--alg", "facmac", "--steps", "400", "--quiet", "--out", "run", cwd=tmp_path)
    said = locfac("evaluate", "--checkpoint", "run/final.pt", "--episodes", "2", cwd=tmp_path)
    assert said.startswith("greedy return over 2 episodes"), said


@pytest.mark.parametrize(
    ("scenario", "settings"),
    [
        ("vmas/navigation", {"n_agents": 3}),
        ("vmas/multi_give_way", {}),
    ],  # the second steers by PID controllers
)
def test_vmas_copies_are_saved_and_restored_exactly(scenario, settings):
    pytest.importorskip("vmas")
    env = make_env(scenario, num_envs=6, seed=0, autoreset_mode="disabled", **settings)
    for _ in range(5):
        env.step(env.random_actions())
    snap = env.snapshot()
    actions = torch.randint(0, env.n_actions, (8, 6, env.n_agents), generator=seeded(3))
    first = [env.step(a)[:3] for a in actions]
    other = make_env(scenario, num_envs=3, seed=9, autoreset_mode="disabled", **settings)
    for _ in range(3):  # its controllers hold errors of their own, which a restore must replace
        other.step(other.random_actions())
    other.restore({k: v[[4, 1, 4]] for k, v in snap.items()})  # any rows, as rollouts take them
    again = [other.step(a[[4, 1, 4]])[:3] for a in actions]
    for mine, theirs in zip(first, again):
        for x, y in zip(mine, theirs):
            assert torch.equal(x[[4, 1, 4]], y)


def test_rollout_discovery_runs_on_vmas(tmp_path):
    pytest.importorskip("vmas")
    env = ["--env", "vmas/navigation", "--env-arg", "n_agents=3", "--env-arg", "max_steps=20"]
    budget = ["--set", "rollout_states=16", "--set", "rollout_horizon=5"]
    said = locfac("discover", *env, "--mode", "rollout", *budget, "--quiet", "--out", "disc", cwd=tmp_path)
    xi = np.load(tmp_path / "disc" / "xi.npy")
    assert xi.shape == (3, 3) and np.isfinite(xi).all() and (xi >= 0).all(), said


def test_a_vmas_scenario_with_only_a_shared_reward_is_split_evenly_when_asked():
    pytest.importorskip("vmas")
    env = make_env("vmas/balance", num_envs=4, seed=0, rewards="shared", n_agents=3)
    _, _, rewards, _, _, _ = env.step(env.random_actions())
    assert torch.allclose(rewards, rewards[:, :1].expand(-1, 3))  # one reward, a third each


def test_a_missing_optional_package_is_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "vmas", None)
    external_spec.cache_clear()
    try:
        with pytest.raises(
            InvalidInput, match=r"no module named 'vmas' \(the VMAS adapter needs it: pip install"
        ):
            env_spec("vmas/navigation")
    finally:
        external_spec.cache_clear()


def readme_env(where: Path) -> Path:
    """The README's complete example env, written out as a user would save it."""
    text = (ROOT / "README.md").read_text()
    section = text.split("### Your own environment", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert len(code.splitlines()) <= 45
    (where / "my_env.py").write_text(code)
    return where / "my_env.py"


def in_process(monkeypatch, capsys, where, *argv):
    """``locfac ARGV`` in this process, from ``where``; what it printed."""
    monkeypatch.chdir(where)
    main([*map(str, argv)])
    return capsys.readouterr().out


def pipeline(monkeypatch, capsys, where, env, *, discover_steps, train_steps):
    """discover -> partition -> train on the top candidate -> evaluate -> render, as a user
    runs them; returns discovery.json and what evaluate printed."""
    run = lambda *argv: in_process(monkeypatch, capsys, where, *argv)  # noqa: E731
    run("discover", *env, "--steps", discover_steps, "--quiet", "--out", "disc")
    run("partition", "--xi", "disc/xi.npy", "--out", "parts")
    top = ["--partition", "parts/partitions.json", "--graph", "disc/graph.json"]
    run("train", *env, "--alg", "locfacmac", *top, "--steps", train_steps, "--quiet", "--out", "run")
    said = run("evaluate", "--checkpoint", "run/final.pt", "--episodes", "4")
    assert re.fullmatch(r"greedy return over 4 episodes: \S+ \(95% CI \S+ to \S+\)\n", said), said
    return json.loads((where / "disc" / "discovery.json").read_text()), said


def test_the_readmes_own_env_runs_discover_partition_train_evaluate(tmp_path, monkeypatch, capsys):
    readme_env(tmp_path)
    env = ["--env", "my_env:Row", "--env-arg", "n_agents=4"]
    # the console script, where the current directory is not on the module path
    said = locfac("envs", "step", *env, "--num-envs", "2", "--steps", "20", cwd=tmp_path)
    assert said.startswith("my_env:Row: 40 env-steps")
    found, _ = pipeline(monkeypatch, capsys, tmp_path, env, discover_steps=6000, train_steps=1000)
    assert {tuple(e) for e in found["edges"]} == {(0, 1), (1, 2), (2, 3), (0, 3)}  # the ring
    assert found["recovery"]["f1"] == 1.0


@pytest.mark.parametrize(
    ("name", "settings"),
    [(TINY, []), ("vmas/navigation", ["--env-arg", "n_agents=3", "--env-arg", "max_steps=20"])],
)
def test_an_external_env_runs_discover_partition_train_evaluate(
    tmp_path, monkeypatch, capsys, name, settings
):
    found, _ = pipeline(
        monkeypatch, capsys, tmp_path, ["--env", name, *settings], discover_steps=1000, train_steps=400
    )
    assert found["recovery"] is None and found["recovery_note"].startswith(
        f"no true graph is known for {name}"
    )
    in_process(
        monkeypatch, capsys, tmp_path, "envs", "render", "--checkpoint", "run/final.pt", "--out", "run.gif"
    )
    assert (tmp_path / "run.gif").stat().st_size > 0


def test_an_installed_plugin_adds_its_env_by_name(tmp_path):
    readme_env(tmp_path)
    info = tmp_path / "row_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: row-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text('[locfacmac.envs]\nrow = "my_env:Row"\n'.replace('"', ""))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    listed = locfac("envs", "list", cwd=elsewhere, extra_path=[tmp_path])
    assert "  row: plugin, my_env:Row" in listed
    said = locfac(
        "envs",
        "step",
        "--env",
        "row",
        "--steps",
        "40",
        "--num-envs",
        "2",
        cwd=elsewhere,
        extra_path=[tmp_path],
    )
    assert said.startswith("row: 80 env-steps")


@pytest.mark.parametrize("backend", ["local", "ray"])
def test_external_envs_reach_every_backends_workers_by_name(tmp_path, backend):
    readme_env(tmp_path)
    (tmp_path / "study.yaml").write_text(
        "name: row\n"
        "envs: [{name: 'my_env:Row', args: {n_agents: 3}}]\n"
        "discovery: {enabled: false}\npartitions: {fixed: []}\nalgorithms: [iql, vdn]\nseeds: [0]\n"
        "steps: 600\ntrain: {num_envs: 4, batch_size: 8, log_interval: 300, test_episodes: 4}\n"
        "evaluation: {episodes: 4}\n"
    )
    said = locfac(
        "study",
        "--config",
        "study.yaml",
        "--backend",
        backend,
        "--workers",
        "2",
        "--quiet",
        "--out",
        "s",
        cwd=tmp_path,
    )
    rows = list(csv.DictReader((tmp_path / "s" / "results.csv").open()))
    assert sorted(r["alg"] for r in rows) == ["iql", "vdn"] and {r["env"] for r in rows} == {"my_env-Row"}, (
        said
    )


def test_a_first_train_command_on_an_env_without_a_graph_runs_at_kappa_0_and_says_so(tmp_path, capsys):
    out = tmp_path / "run"
    main(["train", "--env", TINY, "--steps", "120", "--num-envs", "4", "--quiet", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert err == (
        f"note: {TINY} has no known dependency graph, so kappa is 0 (each block's mixer reads its own agents); "
        f"for kappa 1, discover one (locfac discover --env {TINY} --out DIR) and add --graph DIR/graph.json "
        "--kappa 1"
    )
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert (saved["kappa"], saved["partition"]) == (0, "singletons")
    # a kappa asked for is kept, and then it needs a graph
    with pytest.raises(SystemExit):
        main(["train", "--env", TINY, "--kappa", "1", "--quiet", "--out", str(tmp_path / "k1")])
    assert "has no known dependency graph" in capsys.readouterr().err
