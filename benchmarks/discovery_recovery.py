"""How well discovery recovers each env's true graph, over several seeds (the issue's goals).

For every seed: the edges kept, precision, recall and f1 of the graph, ROC AUC of xi as
an edge score, the share of true edges that cleared their noise floor (where the mode
measures one), mean xi on true edges over mean xi elsewhere, the ratio of Otsu's two classes (under
``depgraph.graph.ONE_CLASS`` they count as one), and the wall time; then the
median of each column, and how many seeds found the same edge set (NaN where there is no
true graph, or it has no edges).  Every run is ``locfac discover`` with the given settings.

    python -m benchmarks.discovery_recovery --env bcn [--mode rollout] [--seeds 0 1 2 3 4]
        [--env-args JSON] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
from collections import Counter

import numpy as np

from depgraph.discover_config import discover_config
from depgraph.discovery import discover
from depgraph.graph import class_ratio, off_diagonal, otsu_threshold, recovery
from depgraph.report import discovered_graph
from groundwork.settings import parse_pairs
from locfacmac.envs import make_env

COLUMNS = (
    "edges",
    "precision",
    "recall",
    "f1",
    "roc_auc",
    "true_significant",
    "within_across",
    "otsu_ratio",
    "wall_s",
)


def within_across(xi: np.ndarray, edges: list[tuple[int, int]]) -> float:
    """Mean symmetrised xi over the true edges divided by its mean over the other pairs."""
    on = np.zeros_like(xi, dtype=bool)
    for a, b in edges:
        on[a, b] = on[b, a] = True
    off = ~on & ~np.eye(len(xi), dtype=bool)
    inside, outside = xi[on].mean(), xi[off].mean() if off.any() else 0.0
    return float("inf") if outside == 0 else float(inside / outside)


def one_seed(overrides: dict, seed: int) -> tuple[dict[str, float], frozenset, frozenset]:
    """The seed's figures, its edge set and its significant pairs (for how stable each is
    across seeds)."""
    config = discover_config({**overrides, "seed": seed})
    found = discover(config, show_progress=False)
    truth = make_env(config.env, **config.env_args).true_graph()
    xi, graph, _ = discovered_graph(found.xi, config, found.evidence)
    nan = float("nan")
    values = off_diagonal(xi)
    row = {"edges": graph.number_of_edges(), "wall_s": found.wall_s, "true_significant": nan}
    row["otsu_ratio"] = class_ratio(values, otsu_threshold(values))
    row |= dict.fromkeys(("precision", "recall", "f1", "roc_auc", "within_across"), nan)
    if truth is not None:
        row |= recovery(xi, graph, truth)
        if truth.number_of_edges():
            row["within_across"] = within_across(xi, list(truth.edges()))
    if truth is not None and truth.number_of_edges() and found.evidence is not None:
        significant = found.evidence.significant(config.alpha)
        row["true_significant"] = float(
            np.mean([significant[a, b] or significant[b, a] for a, b in truth.edges])
        )
    significant = frozenset()
    if found.evidence is not None:
        significant = frozenset(zip(*np.nonzero(found.evidence.significant(config.alpha)), strict=True))
    return row, frozenset(tuple(sorted(e)) for e in graph.edges), significant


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
    rows, edge_sets, significant_sets = [], [], []
    for seed in args.seeds:
        row, edges, significant = one_seed(overrides, seed)
        rows.append(row)
        edge_sets.append(edges)
        significant_sets.append(significant)
        print(f"{seed:>4}" + "".join(f"{row[c]:>15.3f}" for c in COLUMNS), flush=True)
    print(f"{'med':>4}" + "".join(f"{statistics.median(r[c] for r in rows):>15.3f}" for c in COLUMNS))
    for name, sets in (("edge set", edge_sets), ("significant set (i, j)", significant_sets)):
        common = Counter(sets).most_common(1)[0]
        listed = sorted((int(a), int(b)) for a, b in common[0])
        print(f"the same {name} on {common[1]} of {len(sets)} seeds: {listed}")


if __name__ == "__main__":
    main()
