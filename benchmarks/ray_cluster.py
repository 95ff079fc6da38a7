"""A study on a real two-node Ray cluster, and a node that dies in the middle of a cell.

    python -m benchmarks.ray_cluster [--seeds 3] [--steps 3000]

On this one machine it starts a Ray head node (``ray start --head``) and a second node
(``ray start --address=...``) with its own temp dir, in a private mount namespace in which
the study folder is hidden, as on a node that does not share the driver's file system
(needs root for ``unshare --mount``).  Then:

1. the same small study runs on the local backend, for reference;
2. it runs with ``--backend ray --address HEAD``; as soon as the second node starts its
   second cell, its raylet is killed (SIGKILL);
3. the study must finish with every cell done, the killed cell retried once and no other
   cell run twice, cells finished on both nodes, and ``results.csv`` equal to the local
   run's apart from timing.

It prints what it saw and exits 1 if any check fails.  Each node gets one CPU.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

RAY = str(Path(sys.executable).with_name("ray"))
TIMING = ("wall_s", "env_steps_per_s")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def study_yaml(seeds: int, steps: int) -> dict:
    return {
        "name": "two-nodes",
        "envs": [
            {
                "name": "hallway",
                "label": "h22",
                "args": {"groups": [[0, 1], [2, 3]], "chain_length": 2, "episode_limit": 20},
            }
        ],
        "discovery": {"enabled": False},
        "partitions": {"top": 0, "fixed": ["groups"]},
        "algorithms": ["locfacmac", "qmix"],
        "seeds": list(range(seeds)),
        "steps": steps,
        "train": {
            "threads": 1,
            "num_envs": 4,
            "batch_size": 16,
            "log_interval": 500,
            "test_episodes": 8,
            "checkpoint_interval": 500,
        },
        "evaluation": {"episodes": 16},
    }


def rows_without_timing(path: Path) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in TIMING} for row in csv.DictReader(path.open())]


def locfac(*args: str, **popen) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "studies.cli", *args], **popen)


def raylet_of(temp_dir: Path) -> int | None:
    """The pid of the raylet whose session lives under ``temp_dir``."""
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                argv = (proc / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if argv and argv[0].endswith(b"raylet") and any(str(temp_dir).encode() in a for a in argv):
                return int(proc.name)
    return None


def wait_for_raylet(temp_dir: Path, timeout_s: float = 60) -> None:
    deadline = time.monotonic() + timeout_s
    while raylet_of(temp_dir) is None:
        if time.monotonic() > deadline:
            raise SystemExit(f"no raylet came up under {temp_dir}")
        time.sleep(0.5)


def stop_node(node: subprocess.Popen) -> None:
    """Kill a node started here with everything it started (its own session), leaving
    other Ray runtimes on the machine alone, unlike ``ray stop``."""
    try:
        os.killpg(node.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    node.wait()


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--steps", type=int, default=3000)
    args = parser.parse_args()
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        print("needs root and unshare(1) to hide the study folder from the second node", file=sys.stderr)
        return 2

    root = Path(tempfile.mkdtemp(prefix="locfac-ray-"))
    area = root / "studies"  # hidden on the second node
    area.mkdir()
    config = root / "study.yaml"
    config.write_text(yaml.safe_dump(study_yaml(args.seeds, args.steps)))
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}

    started = time.monotonic()
    local = locfac(
        "study",
        "--config",
        str(config),
        "--out",
        str(area / "local"),
        "--workers",
        "2",
        "--quiet",
        env=env,
        stdout=subprocess.DEVNULL,
    )
    assert local.wait() == 0, "the local study failed"
    print(f"local backend: {time.monotonic() - started:.0f} s")

    port = free_port()
    head_tmp, node_tmp, scratch = root / "ray-head", root / "ray-node2", root / "node2-scratch"
    scratch.mkdir()
    address = f"127.0.0.1:{port}"
    common = ["--num-cpus", "1", "--disable-usage-stats"]
    head = subprocess.Popen(
        [
            RAY,
            "start",
            "--head",
            "--port",
            str(port),
            "--temp-dir",
            str(head_tmp),
            "--include-dashboard",
            "false",
            *common,
            "--block",
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    wait_for_raylet(head_tmp)
    # The second node: its own temp dir and scratch space, and the study folder covered by an
    # empty tmpfs, so its tasks must train in scratch and send the files back.
    hidden = (
        f"mount -t tmpfs none {area} && exec {RAY} start --address {address} --temp-dir {node_tmp} "
        f"{' '.join(common)} --block"
    )
    node2 = subprocess.Popen(
        ["unshare", "--mount", "--propagation", "private", "sh", "-c", hidden],
        start_new_session=True,
        env={**env, "TMPDIR": str(scratch)},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    wait_for_raylet(node_tmp)
    time.sleep(3)  # let it register with the head
    failures = []
    try:
        started = time.monotonic()
        study = locfac(
            "study",
            "--config",
            str(config),
            "--out",
            str(area / "ray"),
            "--backend",
            "ray",
            "--address",
            address,
            "--workers",
            "2",
            "--quiet",
            env=env,
            stdout=subprocess.PIPE,
            text=True,
        )
        killed_cell, seen = None, set()
        while study.poll() is None and killed_cell is None:
            current = list(scratch.glob("*/config.yaml"))  # the second node's cells train in scratch
            seen |= {p.parent for p in current}
            if len(seen) >= 2 and current:  # it is on its second cell
                victim = yaml.safe_load(current[0].read_text())
                killed_cell = f"{victim['alg']} seed {victim['seed']}"
                time.sleep(2)  # well into the cell
                pid = raylet_of(node_tmp)
                print(f"killing the second node's raylet (pid {pid}) during {killed_cell}")
                os.kill(pid, signal.SIGKILL)
            time.sleep(0.2)
        out, _ = study.communicate(timeout=900)
        print(f"ray backend with a node killed: {time.monotonic() - started:.0f} s, exit {study.returncode}")
        print("\n".join("  " + line for line in out.strip().splitlines()))
        if study.returncode != 0 or killed_cell is None:
            failures.append("the study did not finish, or the node was never killed")
        results = {}
        for path in sorted((area / "ray").rglob("result.json")):
            result = json.loads(path.read_text())
            results[str(path.parent.relative_to(area / "ray"))] = result
            print(
                f"  {path.parent.relative_to(area / 'ray')}: {result['status']}, node "
                f"{result.get('node', '?')[:8]}, attempts {result.get('attempts')}"
            )
        nodes = {r.get("node") for r in results.values() if r["status"] == "done"}
        retried = [c for c, r in results.items() if r.get("attempts", 1) > 1]
        if any(r["status"] != "done" for r in results.values()):
            failures.append("a cell did not finish")
        if len(nodes) < 2:
            failures.append(f"cells finished on {len(nodes)} node(s), not both")
        victim_path = killed_cell and f"{killed_cell.split()[0]}/"
        if (
            len(retried) != 1
            or victim_path not in retried[0]
            or not retried[0].endswith(killed_cell.split()[-1])
        ):
            failures.append(f"expected the killed cell alone to be retried, got {retried}")
        if rows_without_timing(area / "ray/results.csv") != rows_without_timing(area / "local/results.csv"):
            failures.append("results.csv differs from the local run's beyond timing")
    finally:
        stop_node(node2)
        stop_node(head)
        shutil.rmtree(root, ignore_errors=True)
    print("all checks hold" if not failures else "FAILED: " + "; ".join(failures))
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
