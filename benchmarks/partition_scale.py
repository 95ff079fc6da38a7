"""Time of every partition proposer (and the scoring of its candidates) at N = 50, 200, 500 agents.

The input is a planted-block affinity (blocks of 10 agents, noise 0.05), dense like a
xi matrix.  Kappa hops are counted on the complete graph of positive affinities (the
worst case) and, in the last column, on the Otsu-thresholded graph as `locfac partition`
does.  Goal: N = 200 with every proposer in at most 30 seconds on 2 cores.

    python -m benchmarks.partition_scale [--sizes 50 200 500]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from depgraph.graph import Threshold, threshold_graph
from partitioning.candidates import propose
from partitioning.proposers import PROPOSERS


def planted(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    labels = np.arange(n) // 10
    a = np.where(labels[:, None] == labels[None, :], 1.0, 0.05) * rng.uniform(0.5, 1.5, (n, n))
    a = (a + a.T) / 2
    np.fill_diagonal(a, 0)
    return a


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[50, 200, 500])
    args = parser.parse_args()
    print(
        f"{'N':>5}"
        + "".join(f"{name:>15}" for name in PROPOSERS)
        + f"{'all together':>15}{'sparse hops':>15}"
    )
    for n in args.sizes:
        a = planted(n)
        times = []
        for name in PROPOSERS:
            start = time.perf_counter()
            propose(a, methods=[name])
            times.append(time.perf_counter() - start)
        start = time.perf_counter()
        candidates = propose(a)
        total = time.perf_counter() - start
        start = time.perf_counter()
        propose(a, hop_graph=threshold_graph(a, Threshold.parse("otsu"))[0])
        sparse = time.perf_counter() - start
        print(
            f"{n:>5}" + "".join(f"{t:>14.2f}s" for t in times) + f"{total:>14.2f}s{sparse:>14.2f}s"
            f"  ({len(candidates)} candidates)",
            flush=True,
        )
        if n == 200:
            print(
                f"goal: N = 200 with every proposer in <= 30 s: {total:.1f} s ({'meets' if total <= 30 else 'MISSES'})"
            )


if __name__ == "__main__":
    main()
