"""From the cells' run directories to ``results.csv``, ``aggregates.csv`` and ``marl_eval.json``.

Per cell (``results.csv``):

- ``final_return``: mean greedy return of ``final.pt`` over the study's evaluation
  episodes (fixed evaluation seed, so every cell faces the same start states);
- ``absolute_return``: marl-eval's absolute metric, the study's headline: ``best.pt``, the
  weights of the cell's best greedy test during training, re-evaluated on ten times the
  evaluation episodes (``studies.cell_run.ABSOLUTE_FACTOR``), with its 95% interval and
  its share of the reference; NaN for cells run before it;
- ``auc``: the area under the greedy test-return curve of ``metrics.csv`` divided by its
  length in env steps, i.e. the curve's mean height (trapezoid rule);
- ``steps_to_90``: the first logged env step at which the test return reached 90% of the
  best test return any cell of the same env reached (empty if never), so the column
  compares algorithms on one bar;
- ``wall_s`` (training), ``env_steps_per_s``, ``mixer_cost`` (sum over blocks of
  |N_kappa(J)|), ``largest_neighbourhood``, the blocks, the status and any error.

Across seeds (``aggregates.csv``, one row per env and variant): for the absolute and the
final return each, the mean and its 95% stratified-bootstrap interval, the interquartile
mean and the median; mean AUC and wall time.  The :data:`HEADLINE` measure (absolute)
picks each algorithm's best variant and carries ``comparisons.csv`` (Loc-FACMAC's best
variant against every other algorithm's best, as the improvement in percent and the
probability of improvement) and the claims.  ``marl_eval.json`` holds the same
evaluations in marl-eval's raw-data layout (env -> task -> algorithm -> run -> step_k /
absolute_metrics).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from groundwork import jsonfile
from groundwork.files import write_text
from groundwork.tables import csv_text, read_rows
from studies.cell_run import read_result
from studies.cells import Cell
from studies.stats import (
    improvement_percent,
    iqm,
    probability_of_improvement,
    probability_of_improvement_interval,
    stratified_bootstrap,
)

RESULT_COLUMNS = (
    "env",
    "alg",
    "partition",
    "variant",
    "kappa",
    "setting",
    "seed",
    "status",
    "final_return",
    "final_return_low",
    "final_return_high",
    "final_fraction_of_reference",
    "absolute_return",
    "absolute_return_low",
    "absolute_return_high",
    "absolute_fraction_of_reference",
    "best_test_return",
    "auc",
    "steps_to_90",
    "wall_s_to_50_reference",
    "wall_s_to_90_reference",
    "t_env",
    "wall_s",
    "env_steps_per_s",
    "n_blocks",
    "mixer_cost",
    "largest_neighbourhood",
    "blocks",
    "error",
)
# the columns that measure time, which differ between two runs of the same cells
TIMING = ("wall_s_to_50_reference", "wall_s_to_90_reference", "wall_s", "env_steps_per_s")
# what :func:`summary` gives of each measure across seeds
STATS = ("mean", "ci_low", "ci_high", "iqm", "median")
AGGREGATE_COLUMNS = (
    "env",
    "variant",
    "alg",
    "partition",
    "kappa",
    "setting",
    "n_blocks",
    "mixer_cost",
    "seeds",
    *(f"{m}_{stat}" for m in ("absolute", "final") for stat in STATS),
    "absolute_fraction_mean",
    "final_fraction_mean",
    "auc_mean",
    "steps_to_90_median",
    "wall_s_to_50_reference_median",
    "wall_s_to_90_reference_median",
    "wall_s_mean",
)

# the measure that picks each algorithm's best variant and carries comparisons and claims
HEADLINE = "absolute"

COMPARISON_COLUMNS = (
    "env",
    "variant",
    "baseline",
    "mean",
    "baseline_mean",
    "improvement_percent",
    "probability_of_improvement",
    "probability_of_improvement_low",
    "probability_of_improvement_high",
)


def read_curve(cell_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(t_env, test_return_mean)`` of a cell's metrics.csv (empty arrays if none)."""
    rows = [r for r in read_rows(cell_dir / "metrics.csv") if r.get("test_return_mean") is not None]
    return (
        np.array([float(r["t_env"]) for r in rows]),
        np.array([float(r["test_return_mean"]) for r in rows]),
    )


def curve_auc(t: np.ndarray, y: np.ndarray) -> float:
    if len(t) == 0:
        return float("nan")
    if len(t) == 1 or t[-1] == t[0]:
        return float(y[-1])
    return float(np.trapezoid(y, t) / (t[-1] - t[0]))


def collect_results(out: Path, cells: list[Cell]) -> list[dict[str, Any]]:
    """One row per cell, with the curve-based columns filled in."""
    rows, curves = [], {}
    for cell in cells:
        result = read_result(out / cell.trained_path) or {"status": "pending"}
        t, y = read_curve(out / cell.trained_path)
        curves[cell.path] = (t, y)
        done = result["status"] == "done"
        wall = result.get("train_wall_s", float("nan"))
        rows.append(
            {
                "env": cell.env,
                "alg": cell.alg,
                "partition": cell.partition,
                "variant": cell.variant,
                "kappa": cell.kappa,
                "setting": cell.setting,
                "seed": cell.seed,
                "status": result["status"],
                "final_return": result.get("final_return", float("nan")) if done else float("nan"),
                "final_return_low": result.get("final_return_low", float("nan")),
                "final_return_high": result.get("final_return_high", float("nan")),
                "final_fraction_of_reference": fraction(result, "final") if done else float("nan"),
                # studies run before the absolute metric have none
                **{
                    f"absolute_return{end}": result.get(f"absolute_return{end}", float("nan"))
                    if done
                    else float("nan")
                    for end in ("", "_low", "_high")
                },
                "absolute_fraction_of_reference": fraction(result, "absolute") if done else float("nan"),
                **{
                    f"wall_s_to_{pct}_reference": wall_to_reference(out / cell.trained_path, pct / 100)
                    for pct in (50, 90)
                },
                "best_test_return": float(y.max()) if len(y) else float("nan"),
                "auc": curve_auc(t, y),
                "t_env": result.get("t_env", int(t[-1]) if len(t) else 0),
                "wall_s": wall,
                "env_steps_per_s": result["t_env"] / wall if done and wall > 0 else float("nan"),
                "n_blocks": len(cell.blocks),
                "mixer_cost": cell.mixer_cost,
                "largest_neighbourhood": cell.largest_neighbourhood,
                "blocks": json.dumps([list(b) for b in cell.blocks]),
                "error": result.get("error", ""),
            }
        )
    for env in {r["env"] for r in rows}:
        best = np.nanmax([r["best_test_return"] for r in rows if r["env"] == env] + [-math.inf])
        bar = best - 0.1 * abs(best)
        for row, cell in zip(rows, cells):
            if row["env"] == env:
                t, y = curves[cell.path]
                reached = np.nonzero(y >= bar)[0] if np.isfinite(bar) else []
                row["steps_to_90"] = int(t[reached[0]]) if len(reached) else float("nan")
    return rows


def fraction(result: dict[str, Any], measure: str) -> float:
    reference = result.get("reference")
    value = result.get(f"{measure}_return", float("nan"))
    return value / reference if reference else float("nan")


def wall_to_reference(cell_dir: Path, share: float) -> float:
    """The training wall time of the first logged test at ``share`` of the reference or above."""
    for row in read_rows(cell_dir / "metrics.csv"):
        reached = row.get("test_fraction_of_reference")
        if reached is not None and reached >= share:
            return float(row["wall_s"])
    return float("nan")


def scores(rows: list[dict[str, Any]], env: str, variant: str, measure: str = HEADLINE) -> np.ndarray:
    """The finished seeds' ``measure`` ("absolute" or "final") return of ``variant`` on ``env``."""
    return np.array(
        [
            r[f"{measure}_return"]
            for r in rows
            if r["env"] == env and r["variant"] == variant and r["status"] == "done"
        ]
    )


def summary(prefix: str, values: np.ndarray) -> dict[str, float]:
    """Mean, its 95% stratified-bootstrap interval, IQM and median of ``values``, named
    ``{prefix}_mean`` and so on (NaN where there are none; no interval from one value)."""
    values = values[np.isfinite(values)]
    if not len(values):
        return {f"{prefix}_{stat}": float("nan") for stat in STATS}
    # one seed resamples to itself: a zero-width interval would read as certainty
    low, high = stratified_bootstrap([values], np.mean) if len(values) > 1 else (float("nan"),) * 2
    return {
        f"{prefix}_mean": float(np.mean(values)),
        f"{prefix}_ci_low": low,
        f"{prefix}_ci_high": high,
        f"{prefix}_iqm": iqm(values),
        f"{prefix}_median": float(np.median(values)),
    }


def aggregate(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (env, variant) over its finished seeds, in the order the cells came."""
    seen: dict[tuple[str, str], dict[str, Any]] = {}
    for r in rows:
        seen.setdefault((r["env"], r["variant"]), r)
    table = []
    for (env, variant), first in seen.items():
        mine = [r for r in rows if r["env"] == env and r["variant"] == variant and r["status"] == "done"]
        table.append(
            {
                "env": env,
                "variant": variant,
                "alg": first["alg"],
                "partition": first["partition"],
                "kappa": first["kappa"],
                "setting": first["setting"],
                "n_blocks": first["n_blocks"],
                "mixer_cost": first["mixer_cost"],
                "seeds": len(mine),
                **summary("absolute", scores(rows, env, variant, "absolute")),
                **summary("final", scores(rows, env, variant, "final")),
                "absolute_fraction_mean": nanmean([r["absolute_fraction_of_reference"] for r in mine]),
                "final_fraction_mean": nanmean([r["final_fraction_of_reference"] for r in mine]),
                **{
                    f"wall_s_to_{pct}_reference_median": nanmedian(
                        [r[f"wall_s_to_{pct}_reference"] for r in mine]
                    )
                    for pct in (50, 90)
                },
                "auc_mean": float(np.mean([r["auc"] for r in mine])) if mine else float("nan"),
                "steps_to_90_median": float(np.nanmedian([r["steps_to_90"] for r in mine]))
                if mine and any(np.isfinite(r["steps_to_90"]) for r in mine)
                else float("nan"),
                "wall_s_mean": float(np.mean([r["wall_s"] for r in mine])) if mine else float("nan"),
            }
        )
    return table


def nanmean(values: list[float]) -> float:
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else float("nan")


def nanmedian(values: list[float]) -> float:
    """The median of the seeds that got there (NaN when none did)."""
    finite = [v for v in values if np.isfinite(v)]
    return float(np.median(finite)) if finite else float("nan")


def best_of(table: list[dict[str, Any]], alg: str) -> dict[str, Any] | None:
    """``alg``'s variant with the highest mean headline return (its best partition and kappa)."""
    rows = [r for r in table if r["alg"] == alg and r["seeds"] and np.isfinite(r[f"{HEADLINE}_mean"])]
    return max(rows, key=lambda r: r[f"{HEADLINE}_mean"]) if rows else None


def comparisons(rows: list[dict[str, Any]], table: list[dict[str, Any]], env: str) -> list[dict[str, Any]]:
    """Loc-FACMAC's best variant on ``env`` against every other algorithm's best variant:
    the improvement of the mean headline return in percent (the paper's headline measure
    was the final return) and the probability of improvement over seeds (NaN where a side
    has one seed)."""
    table = [t for t in table if t["env"] == env]
    ours = best_of(table, "locfacmac")
    if ours is None:
        return []
    found = []
    for alg in dict.fromkeys(t["alg"] for t in table):
        base = best_of(table, alg) if alg != "locfacmac" else None
        if base is not None:
            mine, theirs = scores(rows, env, ours["variant"]), scores(rows, env, base["variant"])
            # one seed's P(improvement) is a single comparison (0, 0.5 or 1): none is given
            paired, nan = min(len(mine), len(theirs)) > 1, float("nan")
            chance = probability_of_improvement([mine], [theirs]) if paired else nan
            band = probability_of_improvement_interval([mine], [theirs]) if paired else (nan, nan)
            found.append(
                {
                    "env": env,
                    "variant": ours["variant"],
                    "baseline": base["variant"],
                    "mean": ours[f"{HEADLINE}_mean"],
                    "baseline_mean": base[f"{HEADLINE}_mean"],
                    "improvement_percent": improvement_percent(
                        ours[f"{HEADLINE}_mean"], base[f"{HEADLINE}_mean"]
                    ),
                    "probability_of_improvement": chance,
                    "probability_of_improvement_low": band[0],
                    "probability_of_improvement_high": band[1],
                }
            )
    return found


def fmt(value: float, digits: int = 3) -> str:
    """A number for the report's text: ``digits`` significant digits, a dash for none."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return f"{value:.{digits}g}"


def marl_eval(out: Path, cells: list[Cell], rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The evaluations in marl-eval's raw-data layout.  Each logged test is a ``step_k``
    (its ``return`` list holds the mean of that test's greedy episodes, as metrics.csv
    keeps no per-episode values); ``absolute_metrics.return`` lists the absolute
    evaluation's per-episode returns (``best.pt`` on ten times the evaluation episodes)."""
    data: dict[str, Any] = {}
    for cell, row in zip(cells, rows):
        if row["status"] != "done":
            continue
        result = read_result(out / cell.trained_path) or {}
        t, y = read_curve(out / cell.trained_path)
        run = {
            f"step_{k}": {"step_count": int(tk), "return": [float(yk)]}
            for k, (tk, yk) in enumerate(zip(t, y))
        }
        run["absolute_metrics"] = {"return": result.get("absolute_returns", [])}
        task = data.setdefault(cell.config.env, {}).setdefault(cell.env, {})
        task.setdefault(cell.variant, {})[f"seed_{cell.seed}"] = run
    return data


def write_results(out: Path, cells: list[Cell], rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """``results.csv``, ``aggregates.csv``, ``comparisons.csv`` and ``marl_eval.json``; returns the aggregates."""
    table = aggregate(rows)
    write_text(out / "results.csv", csv_text(rows, RESULT_COLUMNS))
    write_text(out / "aggregates.csv", csv_text(table, AGGREGATE_COLUMNS))
    found = [c for env in dict.fromkeys(r["env"] for r in rows) for c in comparisons(rows, table, env)]
    write_text(out / "comparisons.csv", csv_text(found, COMPARISON_COLUMNS))
    write_text(out / "marl_eval.json", jsonfile.dumps(marl_eval(out, cells, rows)))
    return table
