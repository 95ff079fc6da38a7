"""The locality dividend: how each algorithm's share of the reference changes as the team grows.

A study that runs one env at two or more team sizes (the ``scale`` preset: multi_cartpole
at 6 to 48 carts, bcn at 3 x 3 to 6 x 6) gets, per env, the headline (absolute) return as
a share of the env's reference against N for each algorithm's best variant, and
Loc-FACMAC's margin over FACMAC: the per-seed difference of the two shares, paired by
seed.  Whether the margin grows is read off the least-squares slope of the margins
against log2 N, with a 95% interval from a bootstrap that resamples seeds within each N.
The answer is "grows" or "shrinks" only when that interval excludes 0.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from locfacmac.envs.drawing import colour, new_figure, save_figure
from studies.cells import Cell
from studies.results import best_of, fmt, summary
from studies.stats import stratified_bootstrap

COLUMNS = (
    "env",
    "n_agents",
    "env_label",
    "alg",
    "variant",
    "seeds",
    "share_mean",
    "share_ci_low",
    "share_ci_high",
)
MARGIN_OF, OVER = "locfacmac", "facmac"


def signed(value: float) -> str:
    return f"{round(value, 3) + 0.0:+.3f}"  # + 0.0: no "-0.000"


def team_sizes(cells: list[Cell]) -> dict[str, dict[int, str]]:
    """``{env name: {N: env key}}`` for every env the study runs at two or more team sizes."""
    found: dict[str, dict[int, str]] = {}
    for cell in cells:
        n = sum(len(block) for block in cell.blocks)
        found.setdefault(cell.config.env, {}).setdefault(n, cell.env)
    return {env: dict(sorted(sizes.items())) for env, sizes in found.items() if len(sizes) > 1}


def seed_shares(rows: list[dict[str, Any]], env_key: str, variant: str) -> dict[int, float]:
    """``{seed: absolute share of the reference}`` of the finished cells of ``variant``."""
    return {
        r["seed"]: r["absolute_fraction_of_reference"]
        for r in rows
        if r["env"] == env_key
        and r["variant"] == variant
        and r["status"] == "done"
        and math.isfinite(r["absolute_fraction_of_reference"])
    }


def share_rows(
    env: str, sizes: dict[int, str], rows: list[dict[str, Any]], table: list[dict[str, Any]]
) -> list[dict[str, Any]]:
    """One row per (N, algorithm): the mean share over seeds of the algorithm's best variant."""
    out = []
    for n, key in sizes.items():
        env_table = [t for t in table if t["env"] == key]
        for alg in dict.fromkeys(t["alg"] for t in env_table):
            best = best_of(env_table, alg)
            if best is None:
                continue
            values = np.array(list(seed_shares(rows, key, best["variant"]).values()))
            stats = summary("share", values)
            out.append(
                {
                    "env": env,
                    "n_agents": n,
                    "env_label": key,
                    "alg": alg,
                    "variant": best["variant"],
                    "seeds": len(values),
                    **{k: stats[k] for k in ("share_mean", "share_ci_low", "share_ci_high")},
                }
            )
    return out


def margins(
    sizes: dict[int, str], rows: list[dict[str, Any]], shares: list[dict[str, Any]]
) -> dict[int, np.ndarray]:
    """``{N: per-seed share of Loc-FACMAC minus FACMAC's}``, on the seeds both finished."""
    variant = {(r["n_agents"], r["alg"]): r["variant"] for r in shares}
    found = {}
    for n, key in sizes.items():
        if (n, MARGIN_OF) in variant and (n, OVER) in variant:
            ours = seed_shares(rows, key, variant[n, MARGIN_OF])
            theirs = seed_shares(rows, key, variant[n, OVER])
            paired = [ours[s] - theirs[s] for s in sorted(ours.keys() & theirs.keys())]
            if paired:
                found[n] = np.array(paired)
    return found


def slope(by_n: dict[int, np.ndarray]) -> float:
    x = np.concatenate([np.full(len(v), math.log2(n)) for n, v in by_n.items()])
    y = np.concatenate(list(by_n.values()))
    return float(np.polyfit(x, y, 1)[0])


def slope_interval(by_n: dict[int, np.ndarray]) -> tuple[float, float]:
    """The 95% interval of :func:`slope`, resampling seeds within each team size."""
    sizes = list(by_n)
    return stratified_bootstrap(
        list(by_n.values()), lambda picked: slope(dict(zip(sizes, picked))), pooled=False
    )


def verdict(env: str, by_n: dict[int, np.ndarray]) -> str:
    """One sentence: does Loc-FACMAC's margin over FACMAC grow with N on ``env``?"""
    if len(by_n) < 2:
        return (
            f"On {env}, Loc-FACMAC and FACMAC both finished at fewer than two team sizes: no trend to read."
        )
    ends = sorted(by_n)
    first, last = ends[0], ends[-1]
    fitted = slope(by_n)
    fewest = min(len(v) for v in by_n.values())
    head = (
        f"On {env}, Loc-FACMAC's margin over FACMAC (share of the reference, paired by seed) is "
        f"{signed(by_n[first].mean())} at N = {first} and {signed(by_n[last].mean())} at N = {last}; its slope is "
        f"{signed(fitted)} per doubling of N"
    )
    if fewest < 2:
        return f"{head}, but some N has a single paired seed, so there is no interval and no verdict."
    low, high = slope_interval(by_n)
    if low > 0:
        trend = "**grows with N**"
    elif high < 0:
        trend = "**shrinks as N grows**"
    else:
        trend = "shows **no clear trend with N** (the slope's interval spans 0)"
    most = max(len(v) for v in by_n.values())
    seeds = str(fewest) if most == fewest else f"{fewest}-{most}"
    return f"{head} (95% CI {signed(low)} to {signed(high)}, {seeds} seeds per N): it {trend}."


def draw_dividend(env: str, shares: list[dict[str, Any]], by_n: dict[int, np.ndarray], path: Path) -> None:
    fig = new_figure(9.0, 3.8, dpi=100)
    left = fig.add_axes((0.07, 0.14, 0.38, 0.7))
    right = fig.add_axes((0.58, 0.14, 0.38, 0.7))
    sizes = sorted({r["n_agents"] for r in shares})
    for k, alg in enumerate(dict.fromkeys(r["alg"] for r in shares)):
        mine = [r for r in shares if r["alg"] == alg and r["seeds"]]
        if not mine:
            continue
        x = [r["n_agents"] for r in mine]
        y = np.array([r["share_mean"] for r in mine])
        err = np.array([[m - r["share_ci_low"], r["share_ci_high"] - m] for r, m in zip(mine, y)]).T
        left.errorbar(x, y, yerr=err, fmt="o-", color=colour(k), capsize=3, label=alg)
    if by_n:
        x = sorted(by_n)
        mean = np.array([by_n[n].mean() for n in x])
        band = np.array([[summary("m", by_n[n])[f"m_ci_{end}"] for end in ("low", "high")] for n in x])
        right.plot(x, mean, "o-", color=colour(0))
        right.fill_between(x, band[:, 0], band[:, 1], color=colour(0), alpha=0.2, linewidth=0)
    right.axhline(0, color="grey", linewidth=0.8)
    for ax in (left, right):
        ax.set_xscale("log", base=2)
        ax.set_xticks(sizes, [str(n) for n in sizes])
        ax.minorticks_off()
        ax.set_xlabel("agents N", fontsize=8)
        ax.tick_params(labelsize=7)
    left.set_ylabel("absolute return / reference (mean, 95% CI)", fontsize=8)
    right.set_ylabel("Loc-FACMAC minus FACMAC (paired by seed)", fontsize=8)
    if left.get_legend_handles_labels()[0]:
        left.legend(fontsize=7, frameon=False)
    fig.suptitle(f"{env}: the locality dividend as the team grows (same env steps at every N)", fontsize=9)
    save_figure(fig, path)


def share_text(row: dict[str, Any]) -> str:
    if row["seeds"] == 1:
        return f"{fmt(row['share_mean'])} (1 seed)"
    return f"{fmt(row['share_mean'])} ({fmt(row['share_ci_low'])} to {fmt(row['share_ci_high'])}, {row['seeds']} seeds)"


def dividend_section(
    out: Path, cells: list[Cell], rows: list[dict[str, Any]], table: list[dict[str, Any]]
) -> tuple[list[str], list[dict[str, Any]]]:
    """The report's lines on every env run at several team sizes, and the rows of ``scaling.csv``."""
    families = team_sizes(cells)
    if not families:
        return [], []
    lines = [
        "## Locality dividend",
        "",
        "Each algorithm's best variant at every team size: the headline (absolute) return as a share of the "
        "env's reference, mean over seeds with a 95% bootstrap interval.  Every cell had the same env steps, "
        "so each agent had the same experience at every N.  The margin is Loc-FACMAC's share minus FACMAC's, "
        "paired by seed; its trend is the least-squares slope against log2 N with a 95% interval from "
        "resampling seeds within each N (`scaling.csv`).",
        "",
    ]
    every = []
    for env, sizes in families.items():
        shares = share_rows(env, sizes, rows, table)
        every += shares
        by_n = margins(sizes, rows, shares)
        name = f"figures/{env}_dividend.png"
        draw_dividend(env, shares, by_n, out / name)
        algs = list(dict.fromkeys(r["alg"] for r in shares))
        cell = {(r["n_agents"], r["alg"]): r for r in shares}
        lines += [
            f"### {env}",
            "",
            f"![locality dividend]({name})",
            "",
            "| N | env | " + " | ".join(algs) + " | margin (Loc-FACMAC - FACMAC) |",
            "|---:|---|" + "---:|" * (len(algs) + 1),
        ]
        for n, key in sizes.items():
            shown = [share_text(cell[n, a]) if (n, a) in cell and cell[n, a]["seeds"] else "–" for a in algs]
            margin = signed(by_n[n].mean()) if n in by_n else "–"
            lines.append(f"| {n} | {key} | " + " | ".join(shown) + f" | {margin} |")
        lines += ["", verdict(env, by_n), ""]
    return lines, every
