"""``report.md`` and its figures: which partition, at what cost, how much better than the baselines.

Per env: the xi heatmap and discovered graph (from the discovery step), the chosen
partitions drawn on the graph kappa hops used, learning curves with 95% bootstrap bands
per algorithm and per partition, the return table (the absolute metric, ``best.pt``
re-evaluated, as the headline, with the final return beside it), Loc-FACMAC's improvement
over each baseline in percent with the probability of improvement, and the partition
ablation (headline return against number of blocks and against training time), and the
paper's claims checked on these runs (``studies.claims``, also ``claims.csv``).  A study that
runs an env at several team sizes also gets the locality dividend (``studies.scaling``,
``scaling.csv``): each algorithm's share of the reference against N.  A short
summary generated from the numbers closes each section.  Curves are written as PNG and
SVG; the rest as PNG.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import time
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np
from matplotlib.ticker import MaxNLocator

from groundwork.files import atomic_path, write_text
from locfacmac.envs.drawing import colour, new_figure, save_figure
from studies.cell_run import ABSOLUTE_FACTOR, read_result
from studies.cells import Cell
from studies.claims import CLAIM_COLUMNS, claim_lines, paper_claims
from studies.report_html import write_html
from studies.results import HEADLINE, best_of, comparisons, csv_text, fmt, read_curve
from studies.scaling import COLUMNS as SCALING_COLUMNS
from studies.scaling import dividend_section
from studies.stats import bootstrap_mean_band
from studies.study_config import StudyConfig

POINTS = 40  # curve grid


def variant_curves(out: Path, cells: list[Cell], variant: str, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """``grid [T]`` and ``curves [S, T]``: the seeds' test returns interpolated on one grid,
    which starts at the first test (before it there is nothing to draw, not a flat line)."""
    found = []
    for cell in cells:
        if cell.variant == variant and (read_result(out / cell.trained_path) or {}).get("status") == "done":
            t, y = read_curve(out / cell.trained_path)
            if len(t):
                found.append((t, y))
    grid = np.linspace(min((t[0] for t, _ in found), default=0), steps, POINTS)
    return grid, np.array([np.interp(grid, t, y) for t, y in found])


def draw_curves(out: Path, cells: list[Cell], variants: list[str], path: Path, title: str) -> list[Path]:
    fig = new_figure(6.4, 4.2, dpi=100)
    ax = fig.add_axes((0.11, 0.12, 0.6, 0.76))
    steps = max(c.config.steps for c in cells)
    for k, variant in enumerate(variants):
        grid, curves = variant_curves(out, cells, variant, steps)
        if not len(curves):
            continue
        low, high = bootstrap_mean_band(curves)
        ax.plot(grid, curves.mean(0), color=colour(k), label=f"{variant} ({len(curves)} seeds)")
        ax.fill_between(grid, low, high, color=colour(k), alpha=0.2, linewidth=0)
    ax.set_xlabel("env steps", fontsize=8)
    ax.set_ylabel("greedy test return", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title(f"{title}\nmean over seeds, 95% bootstrap band", fontsize=9)
    if ax.get_legend_handles_labels()[0]:  # every cell of these variants may have failed
        ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    return save_figure(fig, path, svg=True)


def draw_partitions(
    graph: nx.Graph, partitions: list[tuple[str, tuple[tuple[int, ...], ...]]], path: Path, title: str
) -> list[Path]:
    """Each chosen partition on the dependency graph, nodes coloured by block."""
    n = len(partitions)
    fig = new_figure(3.2 * n, 3.4, dpi=100)
    layout = nx.spring_layout(graph, seed=0) if graph.number_of_edges() else nx.circular_layout(graph)
    for k, (label, blocks) in enumerate(partitions):
        ax = fig.add_axes((k / n + 0.01, 0.02, 1 / n - 0.02, 0.78))
        owner = {a: b for b, block in enumerate(blocks) for a in block}
        nx.draw_networkx(
            graph,
            layout,
            ax=ax,
            node_color=[colour(owner[v]) for v in graph],
            font_color="white",
            node_size=300,
            font_size=7,
        )
        ax.set_title(f"{label}\n{len(blocks)} blocks", fontsize=8)
        ax.axis("off")
    fig.suptitle(title, fontsize=9)
    return save_figure(fig, path)


def draw_ablation(table: list[dict[str, Any]], path: Path, title: str) -> list[Path]:
    """The headline (absolute) return against number of blocks, and against training time."""
    fig = new_figure(9.0, 3.8, dpi=100)
    left = fig.add_axes((0.07, 0.14, 0.38, 0.7))
    right = fig.add_axes((0.56, 0.14, 0.38, 0.7))
    algs = list(dict.fromkeys(r["alg"] for r in table))
    for k, alg in enumerate(algs):
        rows = [r for r in table if r["alg"] == alg and r["seeds"]]
        if not rows:
            continue
        x = [r["n_blocks"] for r in rows]
        y = np.array([r[f"{HEADLINE}_mean"] for r in rows])
        err = np.nan_to_num(  # a one-seed cell has no interval: a bare point
            np.array([[m - r[f"{HEADLINE}_ci_low"], r[f"{HEADLINE}_ci_high"] - m] for r, m in zip(rows, y)]).T
        )
        left.errorbar(x, y, yerr=err, fmt="o", color=colour(k), capsize=3, label=alg)
        right.errorbar([r["wall_s_mean"] for r in rows], y, yerr=err, fmt="o", color=colour(k), capsize=3)
        for r, xi, yi in zip(rows, [r["wall_s_mean"] for r in rows], y):
            right.annotate(r["partition"], (xi, yi), fontsize=6, xytext=(3, 3), textcoords="offset points")
    left.xaxis.set_major_locator(MaxNLocator(integer=True))
    left.set_xlabel("number of blocks", fontsize=8)
    left.set_ylabel("absolute greedy return (best.pt; mean, 95% CI)", fontsize=8)
    right.set_xlabel("training wall time per cell (s)", fontsize=8)
    for ax in (left, right):
        ax.tick_params(labelsize=7)
    if left.get_legend_handles_labels()[0]:
        left.legend(fontsize=7, frameon=False)
    fig.suptitle(title, fontsize=9)
    return save_figure(fig, path)


def steps_text(value: float) -> str:
    return "never" if value is None or math.isnan(value) else f"{value:,.0f}"


def bounds(r: dict[str, Any], measure: str) -> str | None:
    """``measure``'s 95% interval as text, None for a one-seed cell, which has none."""
    low, high = r[f"{measure}_ci_low"], r[f"{measure}_ci_high"]
    return None if np.isnan(low) else f"{fmt(low)} to {fmt(high)}"


def interval(r: dict[str, Any], measure: str) -> str:
    return f"{fmt(r[f'{measure}_mean'])} ({bounds(r, measure) or 'one seed: no interval'})"


def final_table(table: list[dict[str, Any]]) -> list[str]:
    lines = [
        "| variant | blocks | mixer cost | seeds | absolute return (95% CI) | of reference | IQM "
        "| final return (95% CI) | final of reference | AUC | steps to 90% | wall s to 90% of reference | wall s |",
        "|---|---:|---:|---:|---|---:|---:|---|---:|---:|---:|---:|---:|",
    ]
    for r in sorted(table, key=lambda r: -r[f"{HEADLINE}_mean"] if r["seeds"] else math.inf):
        lines.append(
            f"| {r['variant']} | {r['n_blocks']} | {r['mixer_cost']} | {r['seeds']} | "
            f"{interval(r, 'absolute')} | {percent(r['absolute_fraction_mean'])} | {fmt(r['absolute_iqm'])} | "
            f"{interval(r, 'final')} | {percent(r['final_fraction_mean'])} | {fmt(r['auc_mean'])} | "
            f"{steps_text(r['steps_to_90_median'])} | {fmt(r['wall_s_to_90_reference_median'], 4)} | "
            f"{fmt(r['wall_s_mean'], 4)} |"
        )
    if any(0 < r["seeds"] < 4 for r in table):
        lines += ["", "With fewer than 4 seeds the interquartile mean (IQM) trims nothing: it is the mean."]
    return lines


def percent(share: float) -> str:
    return "–" if share is None or not np.isfinite(share) else f"{100 * share:.0f}%"


def comparison_lines(found: list[dict[str, Any]]) -> tuple[list[str], list[str]]:
    """The improvement table of Loc-FACMAC's best partition over every other algorithm's
    best variant, and the phrases the summary quotes."""
    if not found:
        return [], []
    lines = [
        f"Loc-FACMAC here is its best partition, **{found[0]['variant']}**.",
        "",
        "| baseline | its absolute return | Loc-FACMAC improvement | P(Loc-FACMAC > baseline) (95% CI) |",
        "|---|---:|---:|---:|",
    ]
    said = []
    for c in found:
        # a baseline that scored 0 has no percentage to improve on: give the two means instead
        if math.isnan(c["improvement_percent"]):
            gain, phrase = (
                "– (baseline 0)",
                f"{fmt(c['mean'])} against {fmt(c['baseline_mean'])} for {c['baseline']}",
            )
        else:
            gain = f"{fmt(c['improvement_percent'])}%"
            phrase = f"{gain} over {c['baseline']}"
        chance = (
            "– (one seed on a side)"
            if math.isnan(c["probability_of_improvement"])
            else f"{fmt(c['probability_of_improvement'], 2)} ({fmt(c['probability_of_improvement_low'], 2)} "
            f"to {fmt(c['probability_of_improvement_high'], 2)})"
        )
        lines.append(f"| {c['baseline']} | {fmt(c['baseline_mean'])} | {gain} | {chance} |")
        said.append(phrase)
    return lines, said


def env_section(
    out: Path,
    study: StudyConfig,
    env: str,
    cells: list[Cell],
    rows: list[dict[str, Any]],
    table: list[dict[str, Any]],
    claims: list[dict[str, Any]],
) -> list[str]:
    figures = out / "figures"
    lines = [f"## {env}", ""]
    discovery = out / env / "discovery"
    if (discovery / "discovery.json").is_file():
        found = json.loads((discovery / "discovery.json").read_text())
        r = found["recovery"]
        against = (
            # a figure is none (null in the json) where it divides by nothing: no edge found, or none true
            f"Against the env's true graph: precision {fmt(r['precision'], 2)}, recall {fmt(r['recall'], 2)}, "
            f"f1 {fmt(r['f1'], 2)}, ROC AUC of xi {fmt(r['roc_auc'], 2)}."
            if r is not None
            else f"Recovery: {found['recovery_note']}."
        )
        if found.get("note"):  # nothing above the noise floor: the partitions are the trivial ones
            against += (
                f" {found['note'][0].upper()}{found['note'][1:]}; so the partitions proposed are the "
                "singletons and the single block."
            )
        lines += [
            "### Dependency structure",
            "",
            f"Discovery: {found['env_steps']:,} env steps in {found['wall_s']:.0f} s; threshold "
            f"{found['threshold']['rule']} = {found['threshold']['value']:.3g} gave {len(found['edges'])} edges"
            + (f" ({found['threshold']['note']})" if found["threshold"].get("note") else "")
            + ". "
            + against,
            "",
            f"![xi heatmap]({env}/discovery/xi_heatmap.png) ![discovered graph]({env}/discovery/graph.png)",
            "",
        ]
    chosen = list(
        dict.fromkeys((c.partition, c.blocks) for c in cells if c.alg in ("locfacmac", "lomaq", "locppo"))
    )
    if chosen:
        hop_graph = graph_of(cells[0])
        draw_partitions(hop_graph, chosen, figures / f"{env}_partitions.png", f"{env}: partitions trained")
        lines += [
            "### Partitions trained",
            "",
            f"![partitions](figures/{env}_partitions.png)",
            "",
            "| partition | blocks |",
            "|---|---|",
        ]
        lines += [f"| {label} | {json.dumps([list(b) for b in blocks])} |" for label, blocks in chosen]
        lines.append("")
    bests = (best_of(table, alg) for alg in dict.fromkeys(r["alg"] for r in table))
    best_variants = [b["variant"] for b in bests if b is not None]
    draw_curves(out, cells, best_variants, figures / f"{env}_curves_algorithms.png", f"{env}: algorithms")
    lines += ["### Learning curves", "", f"![curves per algorithm](figures/{env}_curves_algorithms.png)", ""]
    partitioned = list(dict.fromkeys(r["variant"] for r in table if r["alg"] in ("locfacmac", "lomaq")))
    if len(partitioned) > 1:
        draw_curves(out, cells, partitioned, figures / f"{env}_curves_partitions.png", f"{env}: partitions")
        lines += [f"![curves per partition](figures/{env}_curves_partitions.png)", ""]
    lines += [
        "### Greedy return: absolute and final",
        "",
        f"The headline is marl-eval's absolute metric: each cell's `best.pt` (the weights of its best greedy "
        f"test during training) re-evaluated at the end on {ABSOLUTE_FACTOR * study.evaluation.episodes} greedy "
        f"episodes, so it does not hang on the luck of the last update; the final return is `final.pt` over "
        f"{study.evaluation.episodes} episodes of the same seed.  Each is a mean over seeds with a 95% "
        "stratified-bootstrap interval; 'of reference' is the mean over seeds of the return as a share of "
        "the env's scripted reference policy (`locfac envs reference`); AUC is the learning curve's mean "
        "height; steps to 90% is the median first step reaching 90% of the best test return seen on this "
        "env; wall s to 90% of reference is the median training time to the first greedy test at 90% of the "
        "reference, over the seeds that got there.",
        "",
    ]
    lines += final_table(table) + [""]
    improvement, said = comparison_lines(comparisons(rows, table, env))
    if improvement:
        lines += ["### Loc-FACMAC against the baselines", ""] + improvement + [""]
    draw_ablation(table, figures / f"{env}_ablation.png", f"{env}: partition ablation and compute trade-off")
    lines += ["### Partition ablation", "", f"![ablation](figures/{env}_ablation.png)", ""]
    if claims:
        lines += ["### The paper's claims, on these runs", ""] + claim_lines(claims) + [""]
    lines += ["### Summary", "", summary_text(env, table, said, claims), ""]
    return lines


def graph_of(cell: Cell) -> nx.Graph:
    from locfacmac.envs import make_env
    from locfacmac.partition_spec import resolve_graph

    return resolve_graph(
        cell.config.graph, make_env(cell.config.env, **cell.config.env_args), cell.config.kappa
    )


def summary_text(env: str, table: list[dict[str, Any]], said: list[str], claims: list[dict[str, Any]]) -> str:
    finished = [r for r in table if r["seeds"]]
    if not finished:
        return f"No cell of {env} finished."
    best = max(finished, key=lambda r: r[f"{HEADLINE}_mean"])
    ci = bounds(best, "absolute")
    spread = f"95% CI {ci}, {best['seeds']} seeds" if ci else "one seed, no interval"
    text = (
        f"On {env} the best variant is **{best['variant']}** ({best['n_blocks']} blocks, mixer cost "
        f"{best['mixer_cost']}): absolute greedy return {fmt(best['absolute_mean'])} ({spread}; "
        f"final {fmt(best['final_mean'])}), trained in {fmt(best['wall_s_mean'], 4)} s per cell."
    )
    ours = best_of(table, "locfacmac")
    if ours is not None and said:
        text += f" Loc-FACMAC's best partition ({ours['variant']}) scores {'; '.join(said)}."
    held = [c["claim"] for c in claims if c["holds"]]
    missed = [c["claim"] for c in claims if not c["holds"]]
    if held:
        text += f" Of the paper's claims, these hold here: {'; '.join(held)}."
    if missed:
        text += f" These do not: {'; '.join(missed)}."
    return text


def repeat_lines(cells: list[Cell]) -> list[str]:
    """Which variants share another's runs, as trained once for both."""
    by_path = {c.path: c for c in cells}
    pairs = dict.fromkeys(
        (c.env, c.variant, by_path[c.same_as].variant) for c in cells if c.same_as is not None
    )
    if not pairs:
        return []
    shared = "; ".join(f"on {env}, **{mine}** is **{theirs}**" for env, mine, theirs in pairs)
    return [
        f"Variants that train the same runs (the same learner, blocks and neighbourhoods) were "
        f"trained once and share their cells: {shared}.",
        "",
    ]


def write_report(
    out: Path, study: StudyConfig, cells: list[Cell], rows: list[dict[str, Any]], table: list[dict[str, Any]]
) -> Path:
    """Figures under ``figures/`` and ``report.md``; returns the report's path."""
    done = sum(r["status"] == "done" for r in rows)
    dividend, scaling = dividend_section(out, cells, rows, table)
    lines = [
        f"# Study: {study.name}",
        "",
        f"Written by `locfac study` on {time.strftime('%Y-%m-%d %H:%M %Z')} ({os.cpu_count()} CPUs). "
        f"{len(rows)} cells ({done} done, {len(rows) - done} not): "
        f"{', '.join(study.algorithms)} on "
        f"{', '.join(f'{e.key} ({e.steps or study.steps:,} env steps per cell)' for e in study.envs)}, "
        f"seeds {list(study.seeds)}, kappa {list(study.kappas)}. Per cell: `results.csv`; across seeds: `aggregates.csv`; "
        + ("Loc-FACMAC against the baselines: `comparisons.csv`; " if compares(study) else "")
        + "the paper's claims: `claims.csv`; for marl-eval: `marl_eval.json`."
        + (" The locality dividend's margins and trend: `scaling.csv`." if dividend else ""),
        "",
    ]
    lines += repeat_lines(cells)
    every_claim = []
    for entry in study.envs:
        env_cells = [c for c in cells if c.env == entry.key]
        env_rows = [r for r in rows if r["env"] == entry.key]
        env_table = [t for t in table if t["env"] == entry.key]
        claims = paper_claims(env_rows, env_table, entry.key)
        every_claim += claims
        lines += env_section(out, study, entry.key, env_cells, env_rows, env_table, claims)
    write_text(out / "claims.csv", csv_text(every_claim, CLAIM_COLUMNS))
    if dividend:
        lines += dividend
        write_text(out / "scaling.csv", csv_text(scaling, SCALING_COLUMNS))
    failed = [f"- `{c.path}`: {r['error']}" for r, c in zip(rows, cells) if r["status"] == "failed"]
    if failed:
        lines += ["## Failed cells", "", *failed, ""]
    path = write_text(out / "report.md", "\n".join(lines))
    write_html(path)
    return path


def compares(study: StudyConfig) -> bool:
    """Whether the study trains Loc-FACMAC and a baseline, so ``comparisons.csv`` has rows."""
    return "locfacmac" in study.algorithms and any(a != "locfacmac" for a in study.algorithms)


def copy_report(out: Path, dest: Path) -> Path:
    """``report.md``, every file it links and the study's tables, copied to ``dest``
    (without the run directories' checkpoints), e.g. to commit under ``results/``."""
    report = (out / "report.md").read_text()
    linked = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    names = [
        "report.md",
        "report.html",
        "study.yaml",
        "results.csv",
        "aggregates.csv",
        "comparisons.csv",
        "claims.csv",
        "scaling.csv",
        "marl_eval.json",
        "cells.csv",
    ]
    for name in names + linked + [p.with_suffix(".svg").as_posix() for p in map(Path, linked)]:
        source = out / name
        if source.is_file():
            with atomic_path(dest / name) as tmp:
                shutil.copyfile(source, tmp)
    return dest / "report.md"
