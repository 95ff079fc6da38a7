"""Faults during a run: two writers on one folder, a full disk, SIGTERM, a user env that
raises or returns NaN, a study that fails in part.  Each ends in one line that says what
was kept, and a run that hit one resumes to the uninterrupted result."""

import contextlib
import errno
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
import yaml

from benchmarks.faults import fill_until_exit
from groundwork.errors import WriteFailed
from groundwork.locks import LOCK
from locfacmac.checkpoint import load_checkpoint, save_checkpoint
from studies.cli import main
from tests.fixtures import faulty_ring
from tests.test_training import QUICK, SMALL, SUBPROCESS_ENV, metrics_without_timing

RING = ["--env", "tests.fixtures.faulty_ring:FaultyRing", "--alg", "qmix", "--num-envs", "4", "--quiet"]
RING_QUICK = ["--set", "log_interval=80", "--set", "checkpoint_interval=80", "--set", "test_episodes=2"]
RING_QUICK += ["--set", "batch_size=4", "--set", "buffer_episodes=32"]


def ring_argv(out, steps=800):
    return ["train", *RING, "--steps", str(steps), "--out", str(out), *RING_QUICK]


def cli_argv(*args):
    return [sys.executable, "-m", "studies.cli", *args]


def train_argv(out, steps=2400, alg="locfacmac"):
    return ["train", *SMALL, "--alg", alg, "--steps", str(steps), "--num-envs", "8", "--quiet"] + [
        "--out",
        str(out),
        *QUICK,
    ]


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """An uninterrupted run of the small hallway, for the resumed runs to match."""
    out = tmp_path_factory.mktemp("whole") / "run"
    assert main(train_argv(out)) == 0
    return metrics_without_timing(out / "metrics.csv")


def wait_for(predicate, timeout=120.0, proc=None):
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline and (proc is None or proc.poll() is None):
        time.sleep(0.05)
    return predicate()


@contextlib.contextmanager
def held(folder):
    """Another process holding ``folder``'s lock, as a running locfac command would."""
    code = (
        "import sys, time\n"
        "from groundwork.locks import exclusive_folder\n"
        f"with exclusive_folder({str(folder)!r}):\n"
        "    print('held', flush=True)\n"
        "    time.sleep(120)\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code], env=SUBPROCESS_ENV, stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout.readline().strip() == "held"
    try:
        yield proc
    finally:
        proc.kill()
        proc.wait()


def tree(folder):
    return sorted((str(p.relative_to(folder)), p.stat().st_size) for p in folder.rglob("*"))


@pytest.mark.parametrize("command", ["train", "resume", "discover", "partition", "study"])
def test_a_second_writer_gets_one_line_naming_the_holders_pid_and_writes_nothing(tmp_path, capsys, command):
    out = tmp_path / "out"
    xi = tmp_path / "xi.csv"
    xi.write_text("0,1,0\n1,0,1\n0,1,0\n")
    argv = {
        "train": train_argv(out),
        "resume": [*train_argv(out), "--resume"],
        "discover": ["discover", *SMALL, "--mode", "rollout", "--out", str(out)],
        "partition": ["partition", "--xi", str(xi), "--out", str(out)],
        "study": ["study", "--preset", "quick", "--out", str(out)],
    }[command]
    with held(out) as holder:
        before = tree(out)
        with pytest.raises(SystemExit) as exit_:
            main(argv)
        assert tree(out) == before == [(LOCK, len(f"{holder.pid}\n"))]
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2
    assert err == (
        f"error: --out {out} is being written by another locfac process (pid {holder.pid}); wait for it "
        "to end, or stop it, or choose another --out"
    )


def test_a_second_run_on_a_busy_folder_is_refused_and_a_killed_holder_leaves_no_stale_lock(tmp_path, capsys):
    out = tmp_path / "run"
    first = subprocess.Popen(cli_argv(*train_argv(out, steps=100_000)), env=SUBPROCESS_ENV)
    rows = lambda: (out / "metrics.csv").is_file() and len((out / "metrics.csv").read_text().splitlines()) > 2  # noqa: E731
    assert wait_for(lambda: rows() and (out / "checkpoint.pt").is_file(), proc=first)
    with pytest.raises(SystemExit) as second:
        main(train_argv(out))
    assert second.value.code == 2
    assert f"is being written by another locfac process (pid {first.pid})" in capsys.readouterr().err
    first.kill()  # outright: the kernel drops its lock, and the next writer takes it
    first.wait()
    assert (out / LOCK).read_text().strip() == str(first.pid)  # the file stays, its lock does not
    t_env = [int(r["t_env"]) for r in metrics_without_timing(out / "metrics.csv")]
    assert t_env == sorted(set(t_env)), "rows of two runs in one metrics.csv"
    assert main([*train_argv(out, steps=t_env[-1] + 600), "--resume"]) == 0
    assert (out / LOCK).read_text().strip() == str(os.getpid())


def test_bad_input_found_after_the_lock_leaves_no_folder_behind(tmp_path, capsys):
    out = tmp_path / "deep" / "run"
    with pytest.raises(SystemExit):
        main(["train", *SMALL, "--partition", "[[0, 1], [2, 3]]", "--out", str(out)])  # misses agent 4
    assert "partition" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_torchs_zip_writer_failure_is_the_write_error_it_hides(tmp_path, monkeypatch):
    import locfacmac.checkpoint as checkpoint

    real_open = open

    def full_disk(path, mode="r", *args, **kwargs):
        handle = real_open(path, mode, *args, **kwargs)
        if "w" not in mode:
            return handle

        class Full:
            def __getattr__(self, name):
                return getattr(handle, name)

            def write(self, data):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

            def __enter__(self):
                return self

            def __exit__(self, *exc):
                handle.close()

        return Full()

    save_checkpoint(tmp_path / "checkpoint.pt", {"weights": torch.arange(4)})
    monkeypatch.setattr(checkpoint, "open", full_disk, raising=False)
    with pytest.raises(WriteFailed) as raised:
        save_checkpoint(tmp_path / "checkpoint.pt", {"weights": torch.zeros(100_000)})
    assert str(raised.value) == f"no space left on device while writing {tmp_path / 'checkpoint.pt'}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.pt"]  # no temporary left
    assert torch.equal(load_checkpoint(tmp_path / "checkpoint.pt")["weights"], torch.arange(4))


@pytest.fixture
def small_disk(tmp_path):
    """A 16 MB tmpfs, where this machine lets a test mount one."""
    where = tmp_path / "disk"
    where.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=16m", "tmpfs", str(where)], capture_output=True
    )
    if mounted.returncode != 0:
        pytest.skip(
            f"cannot mount a tmpfs here ({mounted.stderr.strip()}); the zip-writer test covers the mapping"
        )
    yield where
    subprocess.run(["umount", "-l", str(where)], check=True)


def test_a_full_disk_is_one_line_naming_the_file_and_the_last_checkpoint_and_resumes_when_freed(
    small_disk, whole
):
    out = small_disk / "run"
    proc = subprocess.Popen(cli_argv(*train_argv(out)), env=SUBPROCESS_ENV, stderr=subprocess.PIPE, text=True)
    assert wait_for(lambda: (out / "checkpoint.pt").is_file(), proc=proc)
    fill_until_exit(small_disk / "filler", proc)
    code = proc.wait(timeout=120)
    err = proc.stderr.read().strip().splitlines()
    assert code == 1 and len(err) == 1 and "Traceback" not in err[0], err
    kept = load_checkpoint(out / "checkpoint.pt")["progress"]["t_env"]
    assert err[0].startswith("error: no space left on device while writing " + str(out)), err
    assert f"; the last complete checkpoint is at t_env {kept:,} ({out / 'checkpoint.pt'}); " in err[0]
    assert not list(out.glob(".*.tmp")), "a temporary file was left behind"
    (small_disk / "filler").unlink()
    resume = shlex.split(err[0].split("then continue with: ")[1])
    assert resume[0] == "locfac" and resume[-1] == "--resume"
    subprocess.run(cli_argv(*resume[1:]), env=SUBPROCESS_ENV, check=True, capture_output=True)
    assert metrics_without_timing(out / "metrics.csv") == whole


def sigterm_until_stopped(proc):
    proc.send_signal(signal.SIGTERM)
    try:
        return proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail("SIGTERM did not stop the run within 60 s")


def test_sigterm_checkpoints_at_the_next_safe_point_exits_143_and_resumes_to_the_uninterrupted_run(
    tmp_path, whole
):
    out = tmp_path / "run"
    proc = subprocess.Popen(cli_argv(*train_argv(out)), env=SUBPROCESS_ENV, stderr=subprocess.PIPE, text=True)
    assert wait_for(lambda: (out / "checkpoint.pt").is_file(), proc=proc)
    periodic = load_checkpoint(out / "checkpoint.pt")["progress"]["t_env"]
    assert sigterm_until_stopped(proc) == 143
    err = proc.stderr.read().strip()
    at = load_checkpoint(out / "checkpoint.pt")["progress"]
    assert err == (
        f"stopped by SIGTERM: wrote a checkpoint at t_env {at['t_env']:,} in {out / 'checkpoint.pt'}; "
        "the same command with --resume continues from it"
    )
    assert at["t_env"] >= periodic and not at["finished"] and not (out / "final.pt").exists()
    assert main([*train_argv(out), "--resume"]) == 0
    assert metrics_without_timing(out / "metrics.csv") == whole


STUDY = {
    "name": "stoppable",
    "envs": [{"name": "hallway", "label": "h23", "args": {"groups": [[0, 1], [2, 3, 4]], "chain_length": 3}}],
    "discovery": {"enabled": False},
    "partitions": {"top": 0, "fixed": ["groups"]},
    "algorithms": ["locfacmac", "qmix"],
    "seeds": [0],
    "steps": 100_000,
    "train": {"num_envs": 8, "batch_size": 8, "log_interval": 400, "checkpoint_interval": 100_000}
    | {"test_episodes": 4, "buffer_episodes": 64},
    "evaluation": {"episodes": 4},
}


@pytest.mark.parametrize("backend", ["local", "ray"])
def test_a_study_passes_sigterm_to_its_cells_which_checkpoint_and_resume(tmp_path, backend):
    if backend == "ray":
        pytest.importorskip("ray")
    config = tmp_path / "study.yaml"
    config.write_text(yaml.safe_dump(STUDY))
    out = tmp_path / "out"
    argv = cli_argv("study", "--config", str(config), "--out", str(out), "--workers", "2", "--quiet")
    proc = subprocess.Popen(
        [*argv, "--backend", backend], env=SUBPROCESS_ENV, stderr=subprocess.PIPE, text=True
    )
    started = lambda: len([p for p in out.rglob("metrics.csv") if len(p.read_text().splitlines()) > 1])  # noqa: E731
    assert wait_for(lambda: started() == 2, timeout=180, proc=proc), "the cells did not start in time"
    assert not list(out.rglob("checkpoint.pt"))  # none before the stop: its interval is the whole run
    code = sigterm_until_stopped(proc)
    err = proc.stderr.read().strip()
    assert code == 143, err
    assert err.splitlines()[-1] == (
        "stopped by SIGTERM: the same command again skips the finished cells and resumes the others"
    )
    saved = {p.parent: load_checkpoint(p)["progress"]["t_env"] for p in out.rglob("checkpoint.pt")}
    assert len(saved) == 2 and all(t > 0 for t in saved.values())
    assert not list(out.rglob("result.json"))
    from studies.pipeline import plan_cells, rerun_lines
    from studies.study_config import study_from_mapping

    lines = rerun_lines(out, plan_cells(study_from_mapping(STUDY), out, show_progress=False))
    assert sorted(lines) == sorted(
        f"resuming {cell.relative_to(out)} from its checkpoint at t_env {t_env:,}"
        for cell, t_env in saved.items()
    )


def test_an_env_that_raises_keeps_its_traceback_then_one_line_and_resumes_once_fixed(
    tmp_path, capsys, monkeypatch
):
    whole = tmp_path / "whole"
    assert main(ring_argv(whole)) == 0
    out = tmp_path / "run"
    faulty_ring.STEPS_TAKEN[0] = 0
    monkeypatch.setenv("FAULTY_RING_RAISE_AFTER", "200")
    assert main(ring_argv(out)) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == "Traceback (most recent call last):"
    assert err[-2] == "RuntimeError: the ring's controller lost its link on step 201"
    kept = load_checkpoint(out / "checkpoint.pt")["progress"]["t_env"]
    assert err[-1].startswith(
        "error: the env tests.fixtures.faulty_ring:FaultyRing raised in a step: RuntimeError: the ring's "
        "controller lost its link on step 201 after t_env "
    )
    assert (
        f"; the last complete checkpoint is at t_env {kept:,} ({out / 'checkpoint.pt'}); then continue with: "
        in (err[-1])
    )
    monkeypatch.delenv("FAULTY_RING_RAISE_AFTER")
    resume = shlex.split(err[-1].split("then continue with: ")[1])
    assert resume == ["locfac", *ring_argv(out), "--resume"]
    assert main(resume[1:]) == 0
    assert metrics_without_timing(out / "metrics.csv") == metrics_without_timing(whole / "metrics.csv")


def test_non_finite_rewards_are_named_as_the_envs_with_the_step(tmp_path, capsys, monkeypatch):
    faulty_ring.STEPS_TAKEN[0] = 0
    monkeypatch.setenv("FAULTY_RING_NAN_AFTER", "300")
    assert main(ring_argv(tmp_path / "run")) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(
        "error: the env tests.fixtures.faulty_ring:FaultyRing returned nan in its rewards (copy 0, step "
    )
    assert (
        ", agent 1 of an episode) after t_env " in err[0] and "; the last complete checkpoint is at" in err[0]
    )
    assert not (tmp_path / "run" / "FAILED").exists()  # not the learner's: the run may go on once fixed


def test_a_study_that_fails_in_part_writes_its_report_exits_1_and_counts_the_failures(
    tmp_path, capsys, monkeypatch
):
    study = {
        "name": "partly",
        "envs": [
            {"name": "tests.fixtures.faulty_ring:FaultyRing", "label": "ring"},
            {"name": "hallway", "label": "h22", "args": {"groups": [[0, 1], [2, 3]], "chain_length": 2}},
        ],
        "discovery": {"enabled": False},
        "partitions": {"top": 0, "fixed": []},
        "algorithms": ["qmix"],
        "seeds": [0],
        "steps": 400,
        "train": {"num_envs": 4, "batch_size": 4, "log_interval": 200, "test_episodes": 2},
        "evaluation": {"episodes": 4},
    }
    config = tmp_path / "study.yaml"
    config.write_text(yaml.safe_dump(study))
    monkeypatch.setenv("FAULTY_RING_RAISE_AFTER", "10")  # the cells' worker processes see it
    code = main(
        ["study", "--config", str(config), "--out", str(tmp_path / "out"), "--workers", "2", "--quiet"]
    )
    err = capsys.readouterr().err.strip()
    assert code == 1
    assert err.splitlines()[-1] == (
        "1 of 2 cells failed (their errors are in the report); the same command again re-runs them"
    )
    assert "No artists" not in err and "Warning" not in err, err
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## Failed cells" in report and "raised in a step: RuntimeError" in report
    assert Path(tmp_path / "out" / "results.csv").is_file()


def test_the_non_finite_check_names_the_tensor_the_copy_the_step_and_the_agent():
    from groundwork.errors import EnvFailed
    from locfacmac.env_faults import check_finite
    from locfacmac.envs import make_env

    env = make_env("hallway")
    obs, rewards, state = torch.zeros(4, 6, 12, 3), torch.zeros(4, 5, 12), torch.zeros(4, 6, 7)
    check_finite(env, rewards=rewards, observations=obs, state=state)  # all finite: nothing said
    check_finite(env, rewards=torch.full((2, 2), 3e38))  # a sum that overflows is not a fault
    obs[1, 0, 2, 0] = float("inf")
    with pytest.raises(EnvFailed, match=r"returned inf in its observations \(copy 1, the reset, agent 2 of"):
        check_finite(env, rewards=rewards, observations=obs, state=state)
    state[3, 4, 1] = float("nan")
    with pytest.raises(
        EnvFailed, match=r"^the env hallway returned nan in its state \(copy 3, after step 4 of"
    ):
        check_finite(env, state=state)


def test_a_failed_start_removes_only_the_empty_folders_it_made(tmp_path):
    from groundwork.errors import InvalidInput
    from groundwork.locks import exclusive_folder

    mine, theirs = tmp_path / "study" / "alg" / "seed0", tmp_path / "study" / "alg" / "seed1"
    with pytest.raises(InvalidInput):
        with exclusive_folder(mine):
            theirs.mkdir()  # another cell starts beside this one meanwhile
            (theirs / "metrics.csv").write_text("t_env\n")
            raise InvalidInput("bad partition")
    assert not mine.exists() and (theirs / "metrics.csv").is_file()
