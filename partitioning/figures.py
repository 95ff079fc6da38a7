"""Pictures of candidate partitions: the graph coloured by block, and the quality/cost trade-off."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import networkx as nx  # noqa: E402
import numpy as np  # noqa: E402

from groundwork.files import atomic_path  # noqa: E402
from partitioning.candidates import Candidate  # noqa: E402


def _save(fig, path: Path) -> Path:
    """Write the figure atomically and release it."""
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", dpi=100)
    finally:
        plt.close(fig)
    return path


def draw_candidate(a: np.ndarray, candidate: Candidate, path: str | Path, title: str) -> Path:
    """The graph of ``a`` > 0, nodes coloured by block, N_kappa of the first block shaded."""
    graph = nx.from_numpy_array((a > 0).astype(float))
    layout = nx.spring_layout(graph, seed=0) if graph.number_of_edges() else nx.circular_layout(graph)
    fig, ax = plt.subplots(figsize=(4.8, 4.2))
    cmap = plt.get_cmap("tab20")
    owner = candidate.partition.block_of()
    shaded = set(candidate.neighbourhoods[0])
    nx.draw_networkx_nodes(graph, layout, nodelist=sorted(shaded), node_size=900, node_color="#ffe08a", ax=ax)
    nx.draw_networkx_edges(graph, layout, alpha=0.35, ax=ax)
    nx.draw_networkx_nodes(
        graph, layout, node_color=[cmap(owner[v] % 20) for v in graph], node_size=380, ax=ax
    )
    nx.draw_networkx_labels(graph, layout, font_size=8, ax=ax)
    s = candidate.scores
    ax.set_title(
        f"{title}\n{s['n_blocks']} blocks, silhouette {s['silhouette']:.2f}, mixer cost {s['mixer_cost']}"
        f"\nshaded: N_kappa of block {list(candidate.partition.blocks[0])}",
        fontsize=8,
    )
    ax.axis("off")
    return _save(fig, Path(path))


def pareto_front(points: Sequence[tuple[float, float]]) -> list[int]:
    """Indices of the points no other point beats: lower cost and higher quality."""
    front = []
    for i, (cost, quality) in enumerate(points):
        if not any(c <= cost and q >= quality and (c, q) != (cost, quality) for c, q in points):
            front.append(i)
    return front


def draw_tradeoff(candidates: Sequence[Candidate], path: str | Path) -> Path:
    """Silhouette against mixer cost for every candidate, the Pareto front joined."""
    points = [(c.scores["mixer_cost"], c.scores["silhouette"]) for c in candidates]
    front = sorted(pareto_front(points), key=lambda i: points[i][0])
    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    ax.scatter([p[0] for p in points], [p[1] for p in points], s=18, color="#888888", label="candidate")
    ax.plot(
        [points[i][0] for i in front],
        [points[i][1] for i in front],
        "-o",
        color="#d62728",
        label="Pareto front",
    )
    for i in front:
        ax.annotate(
            f"{candidates[i].scores['n_blocks']} blocks",
            points[i],
            fontsize=7,
            xytext=(4, 4),
            textcoords="offset points",
        )
    ax.set_xlabel("mixer cost: sum over blocks of |N_kappa(J)|")
    ax.set_ylabel("silhouette (quality)")
    ax.legend(fontsize=8)
    ax.set_title("candidate partitions: quality against mixer cost", fontsize=9)
    fig.tight_layout()
    return _save(fig, Path(path))
