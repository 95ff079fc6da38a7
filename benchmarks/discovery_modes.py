"""All-pairs (batched) discovery against the sequential one-pair-at-a-time mode of Algorithm 2.

Both modes see the same number of env steps and updates *per pair* (``--steps``): the
batched mode trains every pair critic in one run of ``--steps``, the sequential mode runs
``--steps`` once per ordered pair.  Printed: both wall times, their ratio (goal >= 10x)
and the Spearman rank correlation of the two xi matrices' off-diagonal entries (goal >= 0.8),
as discovery outputs them (normalised as the env's discovery defaults say) and raw.
A throwaway run first takes the process's one-time costs (about 1.3 s of imports).
For reference, also the rollout mode (xi measured on the simulator, no critics) at its
defaults: its wall time and the Spearman correlation of its xi with each mode's.

    python -m benchmarks.discovery_modes [--steps 3000] [--seed 0] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from scipy.stats import spearmanr

from depgraph.discover_config import discover_config
from depgraph.discovery import discover
from groundwork.settings import parse_pairs

SMALL_HALLWAY = {"groups": [[0, 1], [2, 3]], "chain_length": 2, "episode_limit": 30}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="hallway")
    parser.add_argument("--env-args", default=json.dumps(SMALL_HALLWAY), help="JSON overrides")
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--num-envs", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="any other discovery setting for both modes, e.g. --set pair_policy=greedy",
    )
    args = parser.parse_args()
    base = {
        "env": args.env,
        "env_args": json.loads(args.env_args),
        "steps": args.steps,
        "num_envs": args.num_envs,
        "seed": args.seed,
        **parse_pairs(args.set, "--set"),
    }
    # one-time costs of the process (torch imports its compiler on the first optimiser) go
    # to a throwaway run, not to whichever mode happens to be timed first
    discover(discover_config({**base, "steps": 1, "mode": "batched"}), show_progress=False)
    batched = discover(discover_config({**base, "mode": "batched"}), show_progress=False)
    sequential = discover(discover_config({**base, "mode": "sequential"}), show_progress=False)
    n = batched.xi.shape[0]
    off = ~np.eye(n, dtype=bool)
    rho = spearmanr(batched.xi[off], sequential.xi[off]).statistic
    rho_raw = spearmanr(batched.raw[off], sequential.raw[off]).statistic
    ratio = sequential.wall_s / batched.wall_s
    print(f"{args.env} {args.env_args}: {n * (n - 1)} pairs, {args.steps} env steps per pair")
    print(
        f"batched {batched.wall_s:.1f} s, sequential {sequential.wall_s:.1f} s: {ratio:.1f}x "
        f"({'meets' if ratio >= 10 else 'MISSES'} the 10x goal)"
    )
    config = discover_config(base)
    print(
        f"Spearman rank correlation of the two xi matrices ({config.normalise} normalisation): {rho:.3f} "
        f"({'meets' if rho >= 0.8 else 'MISSES'} the 0.8 goal); before normalisation {rho_raw:.3f}"
    )
    rollout = discover(discover_config({**base, "mode": "rollout"}), show_progress=False)
    print(
        f"rollout (no critics) {rollout.wall_s:.1f} s; Spearman of its xi with batched "
        f"{spearmanr(rollout.xi[off], batched.xi[off]).statistic:.3f}, with sequential "
        f"{spearmanr(rollout.xi[off], sequential.xi[off]).statistic:.3f}"
    )


if __name__ == "__main__":
    main()
