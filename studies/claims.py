"""The paper's three claims, and Loc-PPO's beside them, checked on a study's own numbers
(``claims.csv``, the report).

- **Loc-FACMAC > FACMAC**, **LOMAQ > QMIX** and **Loc-PPO > MAPPO**: each algorithm's best variant (its best
  partition and kappa) against the other's best, by the mean over seeds of the headline
  return (``studies.results.HEADLINE``: the absolute metric, ``best.pt`` re-evaluated),
  with the probability of improvement and whether the two 95% bootstrap intervals are
  disjoint ("separated").  Three seeds rarely separate anything; the columns say so
  rather than leaving it to the reader, and one seed gives neither figure.
- **More blocks is better** (the paper's Section V-D), for each partitioned algorithm with
  its one-block counterpart as the 1-block point (FACMAC is Loc-FACMAC over one block,
  QMIX is LOMAQ over one, MAPPO is Loc-PPO over one with the state's information): the best mean headline return at each number of blocks, and
  whether it never falls as the number of blocks grows.  The Spearman correlation of
  blocks and return over those points is given as well.

A claim is left out when the study lacks what it needs (an algorithm, or two block counts).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import stats

from studies.results import HEADLINE, best_of, fmt, scores
from studies.stats import probability_of_improvement

# (partitioned algorithm, its one-block form): the pairs each claim is checked on
PAIRS = (("locfacmac", "facmac"), ("lomaq", "qmix"), ("locppo", "mappo"))
CLAIM_COLUMNS = ("env", "claim", "holds", "evidence")
NAMES = {
    "locfacmac": "Loc-FACMAC",
    "facmac": "FACMAC",
    "lomaq": "LOMAQ",
    "qmix": "QMIX",
    "locppo": "Loc-PPO",
    "mappo": "MAPPO",
}


def ordering(
    rows: list[dict[str, Any]], table: list[dict[str, Any]], env: str, better: str, worse: str
) -> dict[str, Any] | None:
    a, b = best_of(table, better), best_of(table, worse)
    if a is None or b is None:
        return None
    low, high, mean = f"{HEADLINE}_ci_low", f"{HEADLINE}_ci_high", f"{HEADLINE}_mean"
    if min(a["seeds"], b["seeds"]) < 2:
        # one seed's P(improvement) is a single comparison, 0, 0.5 or 1: not evidence
        spread = "one seed on a side: no interval and no P(improvement)"
    else:
        p = probability_of_improvement([scores(rows, env, a["variant"])], [scores(rows, env, b["variant"])])
        separated = a[low] > b[high] or b[low] > a[high]
        spread = f"P(improvement) {fmt(p, 2)}; 95% intervals {'separated' if separated else 'overlap'}"
    evidence = f"{a['variant']} {fmt(a[mean])} against {b['variant']} {fmt(b[mean])}; {spread}"
    return {
        "env": env,
        "claim": f"{NAMES[better]} > {NAMES[worse]}",
        "holds": a[mean] > b[mean],
        "evidence": evidence,
    }


def blocks_ladder(table: list[dict[str, Any]], env: str, alg: str, one_block: str) -> dict[str, Any] | None:
    mean = f"{HEADLINE}_mean"
    best: dict[int, dict[str, Any]] = {}
    for r in table:
        if r["seeds"] and (r["alg"] == alg or (r["alg"] == one_block and r["n_blocks"] == 1)):
            if r["n_blocks"] not in best or r[mean] > best[r["n_blocks"]][mean]:
                best[r["n_blocks"]] = r
    if len(best) < 2:
        return None
    counts = sorted(best)
    means = [best[n][mean] for n in counts]
    rho = (
        float(stats.spearmanr(counts, means).statistic)
        if len(counts) > 2
        else float(np.sign(means[1] - means[0]))
    )
    points = ", ".join(
        f"{n} block{'s' if n != 1 else ''} {fmt(best[n][mean])} ({best[n]['variant']})" for n in counts
    )
    return {
        "env": env,
        "claim": f"more blocks is better for {NAMES[alg]}",
        "holds": all(x <= y for x, y in zip(means, means[1:])),
        "evidence": f"best per block count: {points}; Spearman {fmt(rho, 2)}",
    }


def paper_claims(rows: list[dict[str, Any]], table: list[dict[str, Any]], env: str) -> list[dict[str, Any]]:
    """The claims that ``env``'s cells can speak to, each with ``holds`` and its evidence."""
    table = [t for t in table if t["env"] == env]
    found = [ordering(rows, table, env, a, b) for a, b in PAIRS]
    found += [blocks_ladder(table, env, a, b) for a, b in PAIRS]
    return [c for c in found if c is not None]


def claim_lines(claims: list[dict[str, Any]]) -> list[str]:
    """The report's table of claims."""
    if not claims:
        return []
    lines = ["| claim | holds here | evidence |", "|---|---|---|"]
    lines += [f"| {c['claim']} | {'**yes**' if c['holds'] else '**no**'} | {c['evidence']} |" for c in claims]
    return lines
