"""From a xi matrix to a dependency graph: checks, symmetrisation, thresholds, recovery scores.

xi[i, j] >= 0 measures how much agent j's action moves agent i's value (paper Section
IV-B); it need not be symmetric.  The graph is undirected, so xi is symmetrised first
(``max`` by default: i and j depend on each other if either one moves the other), then
an edge (i, j) is kept where the symmetrised value passes a threshold:

``0.3``          a number: keep values >= 0.3;
``quantile:Q``   keep values at or above the Q-quantile of the off-diagonal values;
``topk:K``       keep each agent's K largest values (an edge if either end keeps it);
``otsu``         the default, no per-env tuning: Otsu's threshold on the log10 of the
                 off-diagonal values, which splits them into the two classes (edges,
                 non-edges) with the largest between-class variance.  Influence
                 values span orders of magnitude, hence the log.
``gap``          the largest gap between consecutive sorted log10 values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import networkx as nx
import numpy as np
from sklearn.metrics import roc_auc_score

from groundwork.matrices import square_matrix
from partitioning import PartitionError

SYMMETRISE_RULES = ("max", "mean", "min")
FLOOR = 1e-12  # log10 of values at or below this is taken as log10(FLOOR)


def check_xi(xi: np.ndarray, where: str = "xi") -> np.ndarray:
    """``xi`` as a float array, or an error naming what is wrong with it."""
    a = square_matrix(xi, f"{where}: a xi matrix", PartitionError)
    if a.shape[0] < 2:
        raise PartitionError(f"{where}: a xi matrix needs at least 2 agents, got {a.shape[0]}")
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        raise PartitionError(
            f"{where}: xi holds NaN or infinite values (first at row {bad[0]}, column {bad[1]})"
        )
    if (a < 0).any():
        bad = np.argwhere(a < 0)[0]
        raise PartitionError(
            f"{where}: xi must be non-negative (xi[{bad[0]}, {bad[1]}] = {a[tuple(bad)]:.3g})"
        )
    return a


def symmetrise(xi: np.ndarray, rule: str = "max") -> np.ndarray:
    """The symmetric matrix of ``rule`` over (xi_ij, xi_ji), with a zero diagonal."""
    a = check_xi(xi)
    if rule == "max":
        s = np.maximum(a, a.T)
    elif rule == "mean":
        s = (a + a.T) / 2
    elif rule == "min":
        s = np.minimum(a, a.T)
    else:
        raise PartitionError(f"symmetrise rule must be one of {', '.join(SYMMETRISE_RULES)}, got {rule!r}")
    np.fill_diagonal(s, 0.0)
    return s


@dataclass(frozen=True)
class Threshold:
    """A parsed ``--threshold``: ``kind`` in number/quantile/topk/otsu/gap and its parameter."""

    kind: str
    value: float = math.nan

    @classmethod
    def parse(cls, text: str | float) -> Threshold:
        if isinstance(text, (int, float)) and not isinstance(text, bool):
            return cls("number", float(text))
        text = str(text).strip()
        if text in ("otsu", "gap"):
            return cls(text)
        kind, sep, arg = text.partition(":")
        try:
            if not sep:
                return cls("number", _finite(float(text), text))
            value = float(arg)
        except ValueError:
            value = math.nan
        if kind == "quantile" and 0 <= value <= 1:
            return cls("quantile", value)
        if kind == "topk" and value >= 1 and value == int(value):
            return cls("topk", value)
        raise PartitionError(
            f"threshold {text!r}: expected a number, quantile:Q with Q in [0, 1], topk:K with K >= 1, otsu or gap"
        )


def _finite(value: float, text: str) -> float:
    if not math.isfinite(value):
        raise ValueError(text)
    return value


def off_diagonal(matrix: np.ndarray) -> np.ndarray:
    """The values above the diagonal of a symmetric matrix."""
    return matrix[np.triu_indices(matrix.shape[0], 1)]


def otsu_threshold(values: np.ndarray) -> float:
    """Otsu's threshold on ``log10(values)``: the cut maximising the between-class variance."""
    logs = np.sort(np.log10(np.maximum(values, FLOOR)))
    if logs[0] == logs[-1]:
        return float(10 ** logs[0]) * 2  # all equal: no structure, no edges
    n = len(logs)
    best, cut = -1.0, logs[0]
    for k in range(1, n):
        low, high = logs[:k], logs[k:]
        between = k * (n - k) * (low.mean() - high.mean()) ** 2
        if between > best and logs[k] > logs[k - 1]:
            best, cut = between, (logs[k - 1] + logs[k]) / 2
    return float(10**cut)


# Otsu's cut splits any values in two.  Where the geometric means of its two classes lie
# within this factor of each other the values are one class, every pair alike (VMAS
# navigation, where any two agents may collide: xi 0.04-0.12, every pair significant, and
# Otsu's cut kept 2-4 edges, the same set on 1 of 5 seeds), and a cut through them is
# arbitrary.  The classes of the tasks with a known graph lie 4.5-6x (the 6-cart line in
# critic mode) to many orders of magnitude (rollout mode, non-edges at exactly 0) apart.
ONE_CLASS = 3.0


def class_ratio(values: np.ndarray, cut: float) -> float:
    """The geometric mean of ``values`` at or above ``cut`` over that of those below it
    (inf where one side is empty)."""
    logs = np.log10(np.maximum(values, FLOOR))
    high, low = logs[values >= cut], logs[values < cut]
    if not len(high) or not len(low):
        return math.inf
    return float(10 ** (high.mean() - low.mean()))


def gap_threshold(values: np.ndarray) -> float:
    """The middle of the largest gap between consecutive sorted ``log10(values)``."""
    logs = np.sort(np.log10(np.maximum(values, FLOOR)))
    if logs[0] == logs[-1]:
        return float(10 ** logs[0]) * 2
    k = int(np.argmax(np.diff(logs)))
    return float(10 ** ((logs[k] + logs[k + 1]) / 2))


def threshold_graph(sym: np.ndarray, threshold: Threshold) -> tuple[nx.Graph, float]:
    """The graph of ``sym`` (symmetric, zero diagonal) above ``threshold``, and the value used
    (for ``topk``, the smallest kept value).  Edges carry ``weight`` = the symmetrised xi."""
    n = sym.shape[0]
    values = off_diagonal(sym)
    keep = np.zeros_like(sym, dtype=bool)
    if threshold.kind == "topk":
        k = min(int(threshold.value), n - 1)
        masked = sym + np.diag(np.full(n, -np.inf))
        for i in range(n):
            keep[i, np.argsort(-masked[i], kind="stable")[:k]] = True
        keep = keep | keep.T
        used = float(sym[keep].min()) if keep.any() else math.nan
    else:
        if threshold.kind == "number":
            used = threshold.value
        elif threshold.kind == "quantile":
            used = float(np.quantile(values, threshold.value))
        elif threshold.kind == "otsu":
            used = otsu_threshold(values)
        else:
            used = gap_threshold(values)
        keep = sym >= used
    np.fill_diagonal(keep, False)
    graph = nx.Graph()
    graph.add_nodes_from(range(n))
    rows, cols = np.nonzero(np.triu(keep, 1))
    graph.add_weighted_edges_from((int(i), int(j), float(sym[i, j])) for i, j in zip(rows, cols))
    return graph, used


def significant_pairs(significant: np.ndarray, rule: str = "max") -> np.ndarray:
    """The undirected pairs a directed significance ``[N, N]`` supports under ``rule``:
    either direction for ``max`` and ``mean``, both for ``min``."""
    return significant & significant.T if rule == "min" else significant | significant.T


def recovery(sym: np.ndarray, found: nx.Graph, truth: nx.Graph) -> dict[str, float]:
    """Precision, recall and F1 of ``found``'s edges, and the ROC AUC of ``sym`` as an edge
    score, all against ``truth`` (NaN where undefined, e.g. AUC when truth has no edges)."""
    n = sym.shape[0]
    pairs = list(zip(*np.triu_indices(n, 1)))
    true = np.array([truth.has_edge(int(i), int(j)) for i, j in pairs])
    pred = np.array([found.has_edge(int(i), int(j)) for i, j in pairs])
    tp = int((true & pred).sum())
    precision = tp / pred.sum() if pred.sum() else math.nan
    recall = tp / true.sum() if true.sum() else math.nan
    f1 = 2 * tp / (pred.sum() + true.sum()) if pred.sum() + true.sum() else math.nan
    auc = float(roc_auc_score(true, off_diagonal(sym))) if 0 < true.sum() < len(true) else math.nan
    return {"precision": float(precision), "recall": float(recall), "f1": float(f1), "roc_auc": auc}
