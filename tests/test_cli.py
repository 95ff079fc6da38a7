"""The ``locfac`` command line: real help, working env commands, one-line errors with exit code 2."""

import argparse
import subprocess
import sys

import pytest
from PIL import Image

from studies.cli import build_parser, main


def run(*args):
    return subprocess.run([sys.executable, "-m", "studies.cli", *args], capture_output=True, text=True)


def command_paths(parser, path=()):
    """Every command and nested action of the parser, the top level included."""
    yield list(path)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from command_paths(sub, (*path, name))


@pytest.mark.parametrize("command", list(command_paths(build_parser())), ids=" ".join)
def test_every_command_has_help(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([*command, "--help"])
    assert exit_.value.code == 0
    assert len(capsys.readouterr().out) > 100


def test_a_reader_that_stops_early_gets_no_traceback():
    proc = subprocess.Popen(
        [sys.executable, "-m", "studies.cli", "envs", "list"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    proc.stdout.close()  # like `| head` exiting before the first line arrives
    err = proc.stderr.read().decode()
    assert proc.wait() == 1
    assert err == ""


def test_top_level_help_lists_every_command(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for command in ("envs", "train", "discover", "partition", "evaluate", "study"):
        assert f"    {command}" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["study", "--out", "x"], "one of the arguments --preset --config is required"),
        (
            ["study", "--preset", "nope", "--out", "x"],
            "unknown preset 'nope'; presets are ablation-hallway, ablation-learning, bcn",
        ),
        (
            ["study", "--preset", "quick", "--out", "x", "--backend", "slurm"],
            "--backend must be one of local, ray",
        ),
        (["study", "--preset", "quick", "--out", "x", "--address", "a:1"], "--address joins a Ray cluster"),
        (
            ["study", "--preset", "quick", "--out", "x", "--set", "seeds=[]"],
            "seeds must be distinct and at least one",
        ),
    ],
)
def test_study_bad_input_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys, args, message):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        main(args)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_envs_list_and_graph(capsys):
    main(["envs", "list"])
    out = capsys.readouterr().out
    assert all(name in out for name in ("hallway", "multi_cartpole", "bcn"))
    main(["envs", "graph", "--env", "multi_cartpole", "--env-arg", "n_agents=3"])
    out = capsys.readouterr().out
    assert "3 agents, 2 edges" in out and "1: 0 2" in out


def test_envs_step_reports_returns_and_speed(capsys):
    main(
        [
            "envs",
            "step",
            "--env",
            "hallway",
            "--env-arg",
            "groups=[[0,1],[2,3]]",
            "--env-arg",
            "chain_length=2",
            "--num-envs",
            "64",
            "--steps",
            "50",
        ]
    )
    out = capsys.readouterr().out
    assert "3200 env-steps" in out and "episodes ended" in out and "env-steps/s" in out


def test_envs_render_writes_a_gif(tmp_path, capsys):
    out = tmp_path / "bcn.gif"
    main(["envs", "render", "--env", "bcn", "--env-arg", "episode_limit=6", "--out", str(out)])
    with Image.open(out) as gif:
        assert gif.n_frames == 7  # the first observation and six steps
    assert [p.name for p in tmp_path.iterdir()] == ["bcn.gif"], "no temporary file left behind"


@pytest.mark.parametrize(
    "args, message",
    [
        (["envs", "step", "--env", "halway"], "unknown environment 'halway'"),
        (["envs", "step", "--env", "hallway", "--env-arg", "groups=[[0,1],[1,2]]"], "groups overlap"),
        (["envs", "step", "--env", "hallway", "--env-arg", "groups=[[0,1"], "not valid JSON"),
        (["envs", "step", "--env", "hallway", "--env-arg", "groups"], "expects KEY=VALUE"),
        (["envs", "step", "--env", "bcn", "--env-arg", "radius=2"], "unknown setting 'radius'"),
        (["envs", "step", "--env", "bcn", "--num-envs", "0"], "--num-envs must be positive"),
        (["envs", "step", "--env", "bcn", "--steps", "many"], "invalid int value"),
        (["envs", "render", "--env", "bcn", "--out", "x.png"], "must name a .gif file"),
        (["envs", "launch"], "invalid choice"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(args, message, tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "studies.cli", *args], capture_output=True, text=True, cwd=tmp_path
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr
    assert "Traceback" not in result.stderr
    assert list(tmp_path.iterdir()) == [], "nothing half-written"
