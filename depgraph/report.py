"""Everything ``locfac discover`` writes: xi, the graph in every export format, the xi
heatmap, the graph drawing and ``discovery.json`` (settings, threshold, recovery); with a
noise floor ``pairs.csv``, and where a screen chose the pairs, ``measured.npy``."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Rectangle

from depgraph.discover_config import DiscoverConfig
from depgraph.discovery import Discovery, Screen
from depgraph.exports import write_exports, write_npy
from depgraph.graph import (
    ONE_CLASS,
    Threshold,
    class_ratio,
    off_diagonal,
    otsu_threshold,
    recovery,
    significant_pairs,
    symmetrise,
    threshold_graph,
)
from depgraph.significance import Evidence
from groundwork import jsonfile
from groundwork.files import atomic_path, write_text
from groundwork.tables import csv_text
from locfacmac.envs.drawing import new_figure
from locfacmac.envs.tour import draw_graph


def draw_heatmap(
    xi: np.ndarray,
    truth: nx.Graph | None,
    path: str | Path,
    title: str,
    significant: np.ndarray | None = None,
    measured: np.ndarray | None = None,
) -> Path:
    """xi as a heatmap, values annotated, a colour bar, the true graph's edges outlined
    (where there is one), a star on each pair that cleared its noise floor (where the
    mode measures one), and the pairs not ``measured`` (a screen left them out) in grey."""
    n = xi.shape[0]
    size = 2.5 + 0.45 * n
    fig = new_figure(size + 1.0, size, dpi=100)
    ax = fig.add_axes((0.12, 0.1, 0.7, 0.8))
    shown = np.ma.masked_where(np.eye(n, dtype=bool), xi)
    image = ax.imshow(shown, cmap="viridis")
    unseen = np.eye(n, dtype=bool) if measured is None else ~measured
    if measured is not None:  # grey over the pairs left out: their 0 in xi is no measurement
        left = np.ma.masked_where(~(unseen & ~np.eye(n, dtype=bool)), np.ones((n, n)))
        ax.imshow(left, cmap=ListedColormap(["#c8c8c8"]), vmin=0, vmax=1)
    fig.colorbar(image, ax=ax, fraction=0.046, pad=0.04, label="xi_ij")
    if n <= 16:
        top = float(xi.max()) or 1.0
        for i in range(n):
            for j in range(n):
                if not unseen[i, j]:
                    ax.text(
                        j,
                        i,
                        f"{xi[i, j]:.2g}" + ("*" if significant is not None and significant[i, j] else ""),
                        ha="center",
                        va="center",
                        fontsize=6,
                        color="black" if xi[i, j] > 0.6 * top else "white",
                    )
    for u, v in truth.edges if truth is not None else ():
        for a, b in ((u, v), (v, u)):
            ax.add_patch(Rectangle((b - 0.5, a - 0.5), 1, 1, fill=False, edgecolor="#ff4136", linewidth=1.6))
    ax.set_xticks(range(n))
    ax.set_yticks(range(n))
    ax.set_xlabel("j (whose action)", fontsize=8)
    ax.set_ylabel("i (whose value)", fontsize=8)
    ax.tick_params(labelsize=7)
    if significant is not None and n > 16:
        rows, cols = np.nonzero(significant)
        ax.scatter(cols, rows, marker="*", s=12, color="white", linewidths=0)
    legend = "red outline: edges of the true graph" if truth is not None else "no true graph is known"
    if significant is not None:
        legend += f"; *: above its noise floor ({int(significant.sum())} of {n * (n - 1)} pairs)"
    if measured is not None:
        legend += f"\ngrey: not measured ({n * (n - 1) - int(measured.sum())} pairs the screen left out)"
    ax.set_title(f"{title}\n{legend}", fontsize=9)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    return Path(path)


NO_TRUTH = "no true graph is known for {env}, so how well discovery recovered it is not measured"


def recovery_line(summary: dict[str, Any]) -> str:
    """One sentence on how the discovered graph compares with the true one."""
    r = summary["recovery"]
    if r is None:
        return summary["recovery_note"]
    return (
        f"against the true graph precision {r['precision']:.2f}, recall {r['recall']:.2f}, "
        f"f1 {r['f1']:.2f}, roc_auc {r['roc_auc']:.2f}"
    )


def discovered_graph(
    xi: np.ndarray, config: DiscoverConfig, evidence: Evidence | None = None
) -> tuple[np.ndarray, nx.Graph, float]:
    """``xi`` symmetrised and thresholded as ``config`` says: ``(sym, graph, threshold used)``.
    With ``evidence``, an edge the threshold keeps stays only if it cleared its noise
    floor (either direction for ``max`` and ``mean``, both for ``min``), so a task with no
    dependency above noise gets an empty graph whatever Otsu's cut says; and where Otsu's two
    classes are one (:func:`one_class`), every pair that cleared its floor is an edge."""
    sym = symmetrise(xi, config.symmetrise)
    graph, used = threshold_graph(sym, Threshold.parse(config.threshold))
    if evidence is not None:
        if one_class(sym, config) is not None:
            graph, used = threshold_graph(sym, Threshold("number", 0.0))
        keep = significant_pairs(evidence.significant(config.alpha), config.symmetrise)
        graph.remove_edges_from([(u, v) for u, v in list(graph.edges) if not keep[u, v]])
    return sym, graph, used


def one_class(sym: np.ndarray, config: DiscoverConfig) -> float | None:
    """The ratio of Otsu's two classes where it says they are one (below
    ``depgraph.graph.ONE_CLASS``), else None; only for the default threshold.  Its callers
    apply it beside a noise floor only, which then decides the edges alone."""
    if Threshold.parse(config.threshold).kind != "otsu":
        return None
    values = off_diagonal(sym)
    ratio = class_ratio(values, otsu_threshold(values))
    return ratio if ratio < ONE_CLASS else None


ONE_CLASS_NOTE = (
    "Otsu's two classes lie within {ratio:.2g}x of each other (under {limit:g}x): the pairs are one "
    "class, so every pair that cleared the noise floor is an edge"
)


NOTHING_FOUND = (
    "no dependency cleared the noise floor (Holm-corrected, family-wise rate {alpha}): within what "
    "{scope} can tell, no agent's action moves another's return"
)


def edge_evidence(graph: nx.Graph, xi: np.ndarray, evidence: Evidence) -> dict[tuple[int, int], dict]:
    """Per undirected edge ``(u < v)``: the test of its stronger direction."""
    found = {}
    for a, b in graph.edges:
        u, v = min(a, b), max(a, b)
        i, j = (u, v) if xi[u, v] >= xi[v, u] else (v, u)
        found[(u, v)] = {
            "floor": float(evidence.floor[i, j]),
            **{name: float(values[i, j]) for name, values in evidence.details.items()},
            "p_holm": float(evidence.p_adjusted[i, j]),
        }
    return found


def pair_columns(evidence: Evidence, screened: bool = False) -> tuple[str, ...]:
    """``pairs.csv``'s columns: the pair, xi, its floor, the mode's own figures, the test
    (and where a screen chose the pairs, whether the pair was measured and its screen p)."""
    screen = ("measured", "screen_p") if screened else ()
    return ("i", "j", *screen, "xi", "xi_relative", "floor", *evidence.details, "p", "p_holm", "significant")


def evidence_rows(
    xi: np.ndarray, evidence: Evidence, alpha: float, screen: Screen | None = None
) -> list[dict[str, Any]]:
    """One row per ordered pair: xi beside its floor, its scale-free value and its test.
    A pair the screen left out has no xi and no test (None: blank in ``pairs.csv``, null in
    ``discovery.json``), only its screen's p-value: not measured is not xi = 0."""
    relative = evidence.relative(xi)
    significant = evidence.significant(alpha)
    n = xi.shape[0]
    rows = []
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            seen = screen is None or bool(screen.measured[i, j])
            measure = {
                "xi": float(xi[i, j]),
                "xi_relative": float(relative[i, j]),
                "floor": float(evidence.floor[i, j]),
                **{name: float(values[i, j]) for name, values in evidence.details.items()},
                "p": float(evidence.p[i, j]),
                "p_holm": float(evidence.p_adjusted[i, j]),
            }
            if not seen:
                measure = {k: (v if k == "floor" else None) for k, v in measure.items()}
            screened = {} if screen is None else {"measured": seen, "screen_p": float(screen.p[i, j])}
            rows.append({"i": i, "j": j, **screened, **measure, "significant": bool(significant[i, j])})
    return rows


SCREEN_NOTE = (
    "a rollout screen ({states} states, horizon {horizon}, {design}) kept {kept:,} of {pairs:,} ordered pairs "
    "(rollout p at most {cut:g}) for the pair critics; the other {left:,} were not measured (no xi, "
    "no test: measured.npy, and blank in pairs.csv; xi.npy holds 0 there so that partitioners read a "
    "whole matrix)"
)


def screen_summary(screen: Screen, config: DiscoverConfig) -> dict[str, Any]:
    """``discovery.json``'s account of the screen: what it kept, at what cost."""
    n = screen.measured.shape[0]
    kept = int(screen.measured.sum())
    return {
        "method": "rollout",
        "p_cut": config.screen_p,
        "measured_pairs": kept,
        "not_measured": n * (n - 1) - kept,
        "env_steps": screen.env_steps,
        "wall_s": screen.wall_s,
        "note": SCREEN_NOTE.format(
            states=config.group_states if config.rollout_design == "group" else config.rollout_states,
            horizon=config.rollout_horizon,
            design="agents in random groups" if config.rollout_design == "group" else "one agent at a time",
            kept=kept,
            pairs=n * (n - 1),
            cut=config.screen_p,
            left=n * (n - 1) - kept,
        ),
    }


def write_discovery(
    out: str | Path, config: DiscoverConfig, found: Discovery, truth: nx.Graph | None, *, groups: Any = None
) -> dict[str, Any]:
    """Threshold ``found.xi`` and write every output file into ``out``; returns discovery.json's
    content.  Without a ``truth`` (an env nobody knows the graph of) ``recovery`` is null and
    ``recovery_note`` says why."""
    out = Path(out)
    sym, graph, used = discovered_graph(found.xi, config, found.evidence)
    evidence = found.evidence
    write_exports(out, found.xi, graph, edge_evidence(graph, found.raw, evidence) if evidence else None)
    significant = evidence.significant(config.alpha) if evidence is not None else None
    screen = found.screen
    pairs = evidence_rows(found.raw, evidence, config.alpha, screen) if evidence is not None else []
    if evidence is not None:
        write_text(out / "pairs.csv", csv_text(pairs, pair_columns(evidence, screen is not None)))
    if screen is not None:
        write_npy(out / "measured.npy", screen.measured)
    scaled = ""
    if config.normalise != "none":
        write_npy(out / "xi_raw.npy", found.raw)
        scaled = f", {config.normalise}-normalised"
    draw_heatmap(
        found.xi,
        truth,
        out / "xi_heatmap.png",
        f"{config.env}: xi ({config.mode}, {found.env_steps} steps{scaled})",
        significant,
        None if screen is None else screen.measured,
    )
    draw_graph(
        graph, out / "graph.png", f"{config.env}: discovered graph ({graph.number_of_edges()} edges)", groups
    )
    summary = {
        "settings": dataclasses.asdict(config),
        "n_agents": int(found.xi.shape[0]),
        "threshold": {"rule": config.threshold, "value": used},
        "symmetrise": config.symmetrise,
        "edges": sorted([int(u), int(v)] for u, v in graph.edges),
        "wall_s": found.wall_s,
        "env_steps": found.env_steps,
        "recovery": recovery(sym, graph, truth) if truth is not None else None,
        "significance": None,
        "screen": None if screen is None else screen_summary(screen, config),
    }
    if evidence is not None:
        ratio = one_class(sym, config)
        if ratio is not None and graph.number_of_edges():  # else the note below says it all
            summary["threshold"]["note"] = ONE_CLASS_NOTE.format(ratio=ratio, limit=ONE_CLASS)
        summary["significance"] = {
            "test": evidence.test,
            "alpha": config.alpha,
            "scope": evidence.scope,
            "significant_pairs": int(significant.sum()),
            "pairs": pairs,
        }
        if not graph.number_of_edges():
            summary["note"] = NOTHING_FOUND.format(alpha=config.alpha, scope=evidence.scope)
    else:
        summary["significance_note"] = (
            f"the noise floor was turned off (critic_floor false): the edges are the {config.threshold} "
            "cut alone, with no significance"
        )
    if truth is None:
        summary["recovery_note"] = NO_TRUTH.format(env=config.env)
    write_text(out / "discovery.json", jsonfile.dumps(summary))
    return summary
