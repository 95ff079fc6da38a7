"""Bad input that used to end in a traceback, or to pass without a word: every case is one
line on stderr and exit code 2 (or a one-line warning where the input is odd but usable),
checked before any work starts, with nothing half-written left behind."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from studies.cli import main

HALLWAY = ["--env", "hallway", "--env-arg", "groups=[[0,1],[2,3]]", "--env-arg", "chain_length=2"]
ROOT = Path(__file__).resolve().parents[1]
XI = ROOT / "tests/fixtures/hallway_3groups_xi.csv"  # 7 agents in three groups


def error_of(capsys, argv):
    """Run ``locfac argv`` in this process; its one error line (exit code 2 is asserted)."""
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.fixture
def unwritable(tmp_path):
    """A folder nothing can be written into, even by root (immutable where chmod is not enough)."""
    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(0o555)
    immutable = False
    if os.access(folder, os.W_OK):  # root: permission bits do not stop it
        immutable = subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode == 0
        if not immutable:
            pytest.skip("neither chmod nor chattr can make a folder unwritable here")
    yield folder
    if immutable:
        subprocess.run(["chattr", "-i", str(folder)], check=True)
    folder.chmod(0o755)


def writing_commands(out):
    """Every command that writes, with ``out`` as its output."""
    return {
        "train": ["train", *HALLWAY, "--steps", "50", "--out", str(out)],
        "discover": ["discover", *HALLWAY, "--mode", "rollout", "--out", str(out)],
        "partition": ["partition", "--xi", str(XI), "--out", str(out)],
        "study": ["study", "--preset", "quick", "--out", str(out)],
        "tour": ["envs", "tour", "--out", str(out)],
        "render": ["envs", "render", "--env", "bcn", "--out", str(out / "x.gif")],
        "graph": ["envs", "graph", "--env", "bcn", "--out", str(out / "x.png")],
    }


@pytest.mark.parametrize("command", list(writing_commands(Path("x"))))
def test_an_output_under_a_regular_file_is_refused_before_any_work(tmp_path, capsys, command):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    err = error_of(capsys, writing_commands(blocker / "out")[command])
    assert f"{blocker} exists and is not a folder" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


@pytest.mark.parametrize("command", list(writing_commands(Path("x"))))
def test_an_output_that_cannot_be_written_is_refused_before_any_work(unwritable, capsys, command):
    err = error_of(capsys, writing_commands(unwritable / "out")[command])
    assert f"cannot write in {unwritable}" in err
    assert list(unwritable.iterdir()) == []


@pytest.mark.parametrize("command", ["discover", "partition", "train", "study", "tour"])
def test_an_output_folder_that_is_a_regular_file_is_refused(tmp_path, capsys, command):
    target = tmp_path / "taken"
    target.write_text("keep me")
    err = error_of(capsys, writing_commands(target)[command])
    assert f"{target}: exists and is not a folder" in err or f"{target} exists and is not a folder" in err
    assert target.read_text() == "keep me"


def test_rollout_discovery_into_a_file_fails_at_once(tmp_path):
    target = tmp_path / "taken"
    target.write_text("keep me")
    # the 12-agent hallway's rollout discovery takes seconds; the refusal must come first
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "studies.cli",
            "discover",
            "--env",
            "hallway",
            "--mode",
            "rollout",
            "--out",
            str(target),
        ],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
    )
    assert result.returncode == 2 and "exists and is not a folder" in result.stderr
    assert "discover hallway" not in result.stderr, "the discovery ran before the refusal"


def test_render_checks_fps_before_drawing_a_frame(tmp_path, capsys):
    for fps in ("0", "-2", "nan"):
        err = error_of(
            capsys, ["envs", "render", "--env", "bcn", "--fps", fps, "--out", str(tmp_path / "a.gif")]
        )
        assert "--fps must be a positive number" in err
    assert list(tmp_path.iterdir()) == []


def test_render_into_missing_folders_creates_them(tmp_path, capsys):
    out = tmp_path / "new" / "deeper" / "bcn.gif"
    main(["envs", "render", "--env", "bcn", "--env-arg", "episode_limit=2", "--out", str(out)])
    assert out.is_file()


@pytest.mark.parametrize(
    "how",
    [
        ["--set", "env_args=[1,2]"],
        ["--config", "CONFIG"],
        ["--config", "CONFIG", "--env-arg", "chain_length=2"],
    ],
)
def test_env_args_that_are_not_a_mapping_are_refused(tmp_path, capsys, how):
    config = tmp_path / "c.yaml"
    config.write_text("env: hallway\nenv_args: [1, 2]\n")
    argv = [
        "train",
        "--env",
        "hallway",
        *[str(config) if a == "CONFIG" else a for a in how],
        "--out",
        str(tmp_path / "run"),
    ]
    assert "env_args must be a mapping of env settings" in error_of(capsys, argv)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("setting", "hint"),
    [
        ("algorithms=[nonsuch]", """algorithms='["nonsuch"]'"""),
        ("partitions.fixed=[bogus]", """partitions.fixed='["bogus"]'"""),
    ],
)
def test_a_list_of_bare_words_is_called_invalid_json_with_the_quoting_shown(tmp_path, capsys, setting, hint):
    err = error_of(capsys, ["study", "--preset", "quick", "--out", str(tmp_path / "s"), "--set", setting])
    assert "is not valid JSON" in err and hint in err
    assert not (tmp_path / "s").exists()


def test_a_single_word_where_a_list_belongs_is_named(tmp_path, capsys):
    err = error_of(
        capsys,
        ["study", "--preset", "quick", "--out", str(tmp_path / "s"), "--set", "partitions.fixed=groups"],
    )
    assert "study partitions: fixed must be a list, got 'groups'" in err


def test_k_range_beyond_the_agents_is_refused(tmp_path, capsys):
    err = error_of(capsys, ["partition", "--xi", str(XI), "--k-range", "2-9", "--out", str(tmp_path / "p")])
    assert "--k-range 2-9: spectral clustering splits 7 agents into 2 to 6 blocks" in err
    assert not (tmp_path / "p").exists()


def test_an_all_zero_xi_gets_a_warning_and_still_partitions(tmp_path, capsys):
    np.save(tmp_path / "zeros.npy", np.zeros((4, 4)))
    main(["partition", "--xi", str(tmp_path / "zeros.npy"), "--out", str(tmp_path / "p")])
    err = capsys.readouterr().err
    assert err.startswith("warning: the affinity is zero everywhere, so there is no structure to find")
    assert (tmp_path / "p/partitions.json").is_file()


def test_a_graph_with_wrong_node_ids_names_its_file(tmp_path, capsys):
    graph = tmp_path / "g.csv"
    graph.write_text("source,target\n1,2\n2,3\n3,4\n")
    err = error_of(capsys, ["partition", "--graph", str(graph), "--out", str(tmp_path / "p")])
    assert err.startswith(f"error: {graph}: graph nodes must be the agents 0..3")


def test_evaluate_on_a_folder_names_the_checkpoint_inside(tmp_path, capsys):
    run = tmp_path / "run"
    main(
        [
            "train",
            *HALLWAY,
            "--steps",
            "60",
            "--num-envs",
            "2",
            "--set",
            "batch_size=2",
            "--set",
            "test_episodes=2",
            "--set",
            "log_interval=30",
            "--quiet",
            "--out",
            str(run),
        ]
    )
    err = error_of(capsys, ["evaluate", "--checkpoint", str(run)])
    assert f"{run}: is a folder, not a checkpoint file; give {run / 'final.pt'}" in err
    err = error_of(capsys, ["evaluate", "--checkpoint", str(tmp_path)])
    assert "holds no final.pt or checkpoint.pt" in err


def test_a_run_that_diverges_before_its_first_checkpoint_says_why_and_resume_says_the_same(tmp_path, capsys):
    run = tmp_path / "run"
    argv = [
        "train",
        *HALLWAY,
        "--alg",
        "locfacmac",
        "--steps",
        "400",
        "--num-envs",
        "2",
        "--set",
        "batch_size=2",
        "--set",
        "actor_lr=1e30",
        "--set",
        "critic_lr=1e30",
        "--set",
        "test_episodes=2",
        "--quiet",
        "--out",
        str(run),
    ]
    err = error_of(capsys, argv)
    assert "training diverged at t_env" in err and "no checkpoint had been written yet" in err
    note = (run / "FAILED").read_text().strip()
    assert note == err.removeprefix("error: ")
    again = error_of(capsys, [*argv, "--resume"])
    assert f"{run} holds a failed run ({note})" in again
    assert json.dumps(note)  # plain text
