"""How well discovery recovers each env's true graph, over several seeds (the issue's goals).

For every seed: precision, recall and f1 of the thresholded graph, ROC AUC of xi as an
edge score, mean xi on true edges over mean xi elsewhere, and the wall time; then the
median of each column.  Every run is ``locfac discover`` with the given settings.

    python -m benchmarks.discovery_recovery --env bcn [--mode rollout] [--seeds 0 1 2 3 4]
        [--env-args JSON] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics

import numpy as np

from depgraph.discovery import discover, discover_config
from depgraph.graph import recovery
from depgraph.report import discovered_graph
from groundwork.settings import parse_pairs
from locfacmac.envs import make_env

COLUMNS = ("precision", "recall", "f1", "roc_auc", "within_across", "wall_s")


def within_across(xi: np.ndarray, edges: list[tuple[int, int]]) -> float:
    """Mean symmetrised xi over the true edges divided by its mean over the other pairs."""
    on = np.zeros_like(xi, dtype=bool)
    for a, b in edges:
        on[a, b] = on[b, a] = True
    off = ~on & ~np.eye(len(xi), dtype=bool)
    inside, outside = xi[on].mean(), xi[off].mean() if off.any() else 0.0
    return float("inf") if outside == 0 else float(inside / outside)


def one_seed(overrides: dict, seed: int) -> dict[str, float]:
    config = discover_config({**overrides, "seed": seed})
    found = discover(config, show_progress=False)
    truth = make_env(config.env, **config.env_args).true_graph()
    xi, graph, _ = discovered_graph(found.xi, config)
    return {
        **recovery(xi, graph, truth),
        "within_across": within_across(xi, list(truth.edges())),
        "wall_s": found.wall_s,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="bcn")
    parser.add_argument("--env-args", default="{}", help="JSON overrides of the env")
    parser.add_argument("--mode", default="batched")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="any other discovery setting, e.g. --set rollout_states=1024",
    )
    args = parser.parse_args()
    overrides = {
        "env": args.env,
        "env_args": json.loads(args.env_args),
        "mode": args.mode,
        **parse_pairs(args.set, "--set"),
    }
    print(
        f"{args.env} {args.env_args} mode {args.mode} {' '.join(args.set)}; "
        f"{platform.processor() or platform.machine()}"
    )
    print(f"{'seed':>4}" + "".join(f"{c:>15}" for c in COLUMNS))
    rows = []
    for seed in args.seeds:
        row = one_seed(overrides, seed)
        rows.append(row)
        print(f"{seed:>4}" + "".join(f"{row[c]:>15.3f}" for c in COLUMNS), flush=True)
    print(f"{'med':>4}" + "".join(f"{statistics.median(r[c] for r in rows):>15.3f}" for c in COLUMNS))


if __name__ == "__main__":
    main()
