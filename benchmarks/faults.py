"""The faults of a run, each tried ``--tries`` times as a user's machine would make them,
through the ``locfac`` command in processes of its own; prints how each one ended.

A try passes when the fault ends as the house says: two writers on one folder (the
second gets one line naming the holder's pid, exit 2, and the first's rows stay its
own), a full disk (a tmpfs; one line naming the file and the last checkpoint, exit 1,
and once space is freed ``--resume`` ends on the uninterrupted run's metrics), SIGTERM
(exit 143 with a checkpoint written; the seconds from the signal to the exit; the
resumed run matches), the user's env raising (its traceback, then one line with the
``--resume`` command, exit 1; the resumed run matches once the env is fixed), NaN
rewards (one line naming the env's rewards and the step, exit 1) and a study with a
failing env (its report written, exit 1, a last line counting the failed cells, no
matplotlib warnings).  The env is ``tests/fixtures/faulty_ring.py``, the README's ring
with a fault switch.

    python -m benchmarks.faults [--tries 5] [--only NaN]
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import os
import shlex
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from locfacmac.metrics_log import TIMING_COLUMNS

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
RING = ["--env", "tests.fixtures.faulty_ring:FaultyRing", "--alg", "qmix", "--num-envs", "4", "--quiet"]
QUICK = ["--set", "log_interval=80", "--set", "checkpoint_interval=80", "--set", "test_episodes=2"]
QUICK += ["--set", "batch_size=4", "--set", "buffer_episodes=32"]


def train_args(out: Path, steps: int = 2000) -> list[str]:
    return ["train", *RING, "--steps", str(steps), "--out", str(out), *QUICK]


def locfac(*args: str, env: dict | None = None, **popen) -> subprocess.Popen:
    popen.setdefault("stdout", subprocess.DEVNULL)
    return subprocess.Popen(
        [sys.executable, "-m", "studies.cli", *args], env=env or ENV, cwd=ROOT, text=True, **popen
    )


def finish(proc: subprocess.Popen, timeout: float = 300) -> tuple[int, list[str]]:
    _, err = proc.communicate(timeout=timeout)
    return proc.returncode, (err or "").strip().splitlines()


def metrics(out: Path) -> list[dict]:
    return [
        {k: v for k, v in r.items() if k not in TIMING_COLUMNS}
        for r in csv.DictReader(open(out / "metrics.csv"))
    ]


def wait_for(path: Path, proc: subprocess.Popen, timeout: float = 120) -> bool:
    deadline = time.monotonic() + timeout
    while not path.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    return path.exists()


def resume_matches(line: str, out: Path, whole: Path) -> bool:
    """Run the ``--resume`` command a line names; True if it ends on ``whole``'s metrics."""
    command = shlex.split(line.split("then continue with: ")[1])
    code, _ = finish(locfac(*command[1:], stderr=subprocess.PIPE))
    return code == 0 and metrics(out) == metrics(whole)


def two_writers(work: Path, whole: Path) -> tuple[bool, str]:
    out = work / "run"
    first = locfac(*train_args(out, steps=100_000), stderr=subprocess.PIPE)
    wait_for(out / "checkpoint.pt", first)
    code, err = finish(locfac(*train_args(out), stderr=subprocess.PIPE))
    refused = code == 2 and len(err) == 1 and f"(pid {first.pid})" in err[0]
    first.send_signal(signal.SIGTERM)
    finish(first)
    t_env = [int(r["t_env"]) for r in metrics(out)]
    return refused and t_env == sorted(set(t_env)), err[-1] if err else ""


def full_disk(work: Path, whole: Path) -> tuple[bool, str]:
    disk = work / "disk"
    disk.mkdir()
    if subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(disk)], capture_output=True
    ).returncode:
        return False, "cannot mount a tmpfs here"
    try:
        out = disk / "run"
        proc = locfac(*train_args(out), stderr=subprocess.PIPE)
        wait_for(out / "checkpoint.pt", proc)
        fill_until_exit(disk / "filler", proc)
        code, err = finish(proc)
        line = err[-1] if err else ""
        ok = code == 1 and len(err) == 1 and "no space left on device while writing" in line
        ok = ok and "the last complete checkpoint is at t_env" in line
        (disk / "filler").unlink()
        return ok and resume_matches(line, out, whole), line
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def fill_until_exit(filler: Path, proc: subprocess.Popen, timeout: float = 120) -> None:
    """Take every free byte of ``filler``'s disk, and whatever the run frees again (a
    checkpoint replacing the last one frees its pages), until the run ends."""
    deadline = time.monotonic() + timeout
    with open(filler, "wb", buffering=0) as handle:
        while proc.poll() is None and time.monotonic() < deadline:
            for size in (1 << 20, 4096, 1):
                with contextlib.suppress(OSError):
                    while True:
                        handle.write(b"\0" * size)
            time.sleep(0.01)


STOP_SECONDS: list[float] = []


def sigterm(work: Path, whole: Path) -> tuple[bool, str]:
    out = work / "run"
    proc = locfac(*train_args(out), stderr=subprocess.PIPE)
    wait_for(out / "checkpoint.pt", proc)
    sent = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    code, err = finish(proc)
    STOP_SECONDS.append(time.monotonic() - sent)
    line = err[-1] if err else ""
    ok = code == 143 and len(err) == 1 and line.startswith("stopped by SIGTERM: wrote a checkpoint at t_env")
    resumed, _ = finish(locfac(*train_args(out), "--resume", stderr=subprocess.PIPE))
    return ok and resumed == 0 and metrics(out) == metrics(whole), line


def env_raises(work: Path, whole: Path) -> tuple[bool, str]:
    out = work / "run"
    code, err = finish(
        locfac(*train_args(out), env={**ENV, "FAULTY_RING_RAISE_AFTER": "300"}, stderr=subprocess.PIPE)
    )
    line = err[-1] if err else ""
    ok = (
        code == 1
        and err[0] == "Traceback (most recent call last):"
        and "raised in a step: RuntimeError" in line
    )
    return ok and resume_matches(line, out, whole), line


def nan_rewards(work: Path, whole: Path) -> tuple[bool, str]:
    out = work / "run"
    code, err = finish(
        locfac(*train_args(out), env={**ENV, "FAULTY_RING_NAN_AFTER": "300"}, stderr=subprocess.PIPE)
    )
    line = err[-1] if err else ""
    return code == 1 and len(err) == 1 and "returned nan in its rewards (copy 0, step" in line, line


STUDY = """\
name: partly
envs:
  - {name: "tests.fixtures.faulty_ring:FaultyRing", label: ring}
  - {name: hallway, label: h22, args: {groups: [[0, 1], [2, 3]], chain_length: 2}}
discovery: {enabled: false}
partitions: {top: 0, fixed: []}
algorithms: [qmix]
seeds: [0]
steps: 400
train: {num_envs: 4, batch_size: 4, log_interval: 200, test_episodes: 2}
evaluation: {episodes: 4}
"""


def study_in_part(work: Path, whole: Path) -> tuple[bool, str]:
    (work / "study.yaml").write_text(STUDY)
    proc = locfac(
        *("study", "--config", str(work / "study.yaml"), "--out", str(work / "out"), "--quiet"),
        env={**ENV, "FAULTY_RING_RAISE_AFTER": "10"},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    code, err = finish(proc)
    line = err[-1] if err else ""
    ok = code == 1 and line.startswith("1 of 2 cells failed") and (work / "out" / "report.md").is_file()
    return ok and not any("Warning" in e or "No artists" in e for e in err), line


FAULTS: dict[str, Callable[[Path, Path], tuple[bool, str]]] = {
    "two writers on one --out": two_writers,
    "disk full (8 MB tmpfs)": full_disk,
    "SIGTERM mid-run": sigterm,
    "the user's env raises": env_raises,
    "the user's env returns NaN": nan_rewards,
    "one env of a study raises": study_in_part,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tries", type=int, default=5)
    parser.add_argument("--only", help="the faults whose name holds this text (default: all)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        whole = Path(scratch) / "whole"
        code, err = finish(locfac(*train_args(whole), stderr=subprocess.PIPE))
        assert code == 0, err
        for name, fault in FAULTS.items():
            if args.only and args.only not in name:
                continue
            outcomes = []
            for k in range(args.tries):
                work = Path(scratch) / f"{fault.__name__}{k}"
                work.mkdir()
                outcomes.append(fault(work, whole))
            passed = sum(ok for ok, _ in outcomes)
            print(f"{name}: {passed} of {args.tries} as specified")
            print(f"    last line: {outcomes[-1][1]}")
            if not all(ok for ok, _ in outcomes):
                for ok, line in outcomes:
                    if not ok:
                        print(f"    failed try: {line}")
    if STOP_SECONDS:
        print(
            f"SIGTERM to exit: median {statistics.median(STOP_SECONDS):.2f} s, max {max(STOP_SECONDS):.2f} s"
        )


if __name__ == "__main__":
    main()
