"""Whether each xi_ij is more than noise: a noise floor per pair, a test of agent j's
effect on agent i against it, and Holm's correction for the N(N-1) tests made at once.
Each mode measures its floor in its own way; both give an :class:`Evidence`.

Rollout mode (``depgraph.rollouts``) runs every world of a sampled state in copies that
differ only in a_j, all else shared (common random numbers), plus one more copy that
repeats the first copy's a_j.  For each world and agent i it compares two squared
differences of i's discounted return: first copy against a copy with another a_j
(x), and first copy against the repeat (p, the placebo: nothing any agent chose differs).
Where j does not affect i the two are exchangeable: x is nonzero only as often as p is,
and x > p as often as x < p.  Two one-sided tests over all worlds of all states (which
are independent) follow, and a pair's p-value is twice the smaller (Bonferroni):

- a count test: the worlds where x is nonzero against the rate at which p is, pooled
  over every intervened agent for agent i (plus one, so a noise never seen is not taken
  as none).  In a simulator whose copies share every random number, p is exactly 0, so a
  pair with no effect has x = 0 everywhere (p-value 1, never a borderline call), and a
  handful of worlds a true neighbour moves is decisive, however rarely it acts (a cart's
  push changes a neighbour's return in about 1% of worlds within 10 steps);
- a sign test: x > p against x < p, which keeps its power where the env draws noise of
  its own in every copy and the count test has none.

Holm's step-down correction keeps the chance of any false edge among all pairs at most
``alpha`` without assuming the tests independent.

``floor`` is the xi that the env's own noise alone would give (its variance from the
placebo, through xi's estimator); ``relative`` puts xi on a scale that compares across
envs: xi_ij over the variance of agent i's return in the same rollouts.

The critic modes (``depgraph.critic_mode``) train placebo critics beside the pair
critics: the same network, data, targets and updates, for agent i and a ghost of an
agent j, j as it was in another episode of the replay (``ghosts``: another episode of
each batch, or one fixed partner per episode).  The ghost's history
and actions hang together as a real j's do, so its critic picks up the fitting noise a
pair critic of a j that does not affect i would, yet nothing it does reaches i: its xi
is what noise gives.  A few placebos per agent (``placebos_per_agent``, 2: the ghosts of
the next agents after i) are pooled (:func:`placebo_evidence`): log xi of row i's
placebos scatter about a level of their own (agents' values move on different scales)
with a spread common to all rows; a pair is tested by how far its log xi stands above
its row's placebo level in units of that spread (Student's t, the spread estimated from
the placebos alone), Holm over the pairs.  N(N-1) placebos, one per pair, would double
the critics' work; 2N give the test what it needs at 1 + 2 / (N - 1) of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.stats
from torch import Tensor

ALPHA = 0.05  # the family-wise error rate of the default significance test


@dataclass
class PairSums:
    """Running sums over states and worlds, per ordered pair ``[N, N]`` (and per agent
    for returns); ``add`` and ``add_tests`` take agent j's column."""

    n_agents: int

    def __post_init__(self) -> None:
        N = self.n_agents
        self.x, self.x2, self.floor, self.above, self.below, self.worlds = (
            np.zeros((N, N)) for _ in range(6)
        )
        self.changed, self.noisy = np.zeros((N, N)), np.zeros((N, N))
        self.g, self.g2, self.g_count = np.zeros(N), np.zeros(N), 0

    def add(self, j: int, influence: np.ndarray) -> None:
        """``influence [S, N]``: agent j's influence on every agent i at S states."""
        self.x[:, j] += influence.sum(0)
        self.x2[:, j] += (influence**2).sum(0)

    def add_tests(
        self, j: int, base: Tensor, changed: Tensor, repeated: Tensor, A: int, repeats: int
    ) -> None:
        """Returns ``[S, W, N]`` of each world's first copy, a copy with another a_j, and the
        copy that repeats the first one's a_j (see the module docstring)."""
        x = (base - changed).double() ** 2
        p = (base - repeated).double() ** 2
        scale = (base.double() ** 2).mean((0, 1)) + 1e-30  # [N]: ties within rounding
        tie = 1e-12 * scale
        d = x - p
        self.above[:, j] += (d > tie).sum((0, 1)).cpu().numpy()
        self.below[:, j] += (d < -tie).sum((0, 1)).cpu().numpy()
        self.changed[:, j] += (x > tie).sum((0, 1)).cpu().numpy()
        self.noisy[:, j] += (p > tie).sum((0, 1)).cpu().numpy()
        self.worlds[:, j] += x.shape[0] * x.shape[1]
        # the noise's variance is E[p] / 2; xi's estimator sees it as (A-1)/A of it over repeats
        self.floor[:, j] += ((A - 1) / A * p.sum((0, 1)) / 2 / repeats).cpu().numpy()

    def add_returns(self, returns: np.ndarray) -> None:
        """``returns [M, N]``: discounted local returns of M rollouts."""
        self.g += returns.sum(0)
        self.g2 += (returns**2).sum(0)
        self.g_count += returns.shape[0]


@dataclass(frozen=True)
class Evidence:
    """Per ordered pair ``[N, N]`` (zero diagonal): the noise floor, the test's p-value and
    its Holm adjustment, and the mode's own figures (``details``: rollout mode's standard
    error ``se`` over states and the shares of worlds in which a_j moved i's return by more
    than the noise did, ``moved``, and by less, ``unmoved``; its group design's ``se``, and
    the shares of copies that moved i's return among those that moved j, ``moved``, and
    those that did not, ``moved_without``; the critic modes' ``z``); per
    agent, the variance of its return in the same data.  ``test`` says how p was computed
    and ``scope`` what it saw, for the files discovery writes."""

    floor: np.ndarray
    p: np.ndarray
    p_adjusted: np.ndarray
    return_var: np.ndarray
    details: dict[str, np.ndarray]
    test: str
    scope: str

    def significant(self, alpha: float = ALPHA) -> np.ndarray:
        """``[N, N]`` bool: the pairs whose xi clears its floor at family-wise rate ``alpha``."""
        keep = self.p_adjusted <= alpha
        np.fill_diagonal(keep, False)
        return keep

    def relative(self, xi: np.ndarray) -> np.ndarray:
        """xi_ij / Var(G_i): j's influence as a share of the spread of i's own return."""
        var = self.return_var[:, None]
        return np.divide(xi, var, out=np.zeros_like(xi, dtype=float), where=var > 0)


def evidence_from(sums: PairSums, states: int) -> Evidence:
    """The tests of :class:`Evidence` from the sums over ``states`` states per pair."""
    S = max(states, 1)
    var_x = np.maximum(sums.x2 / S - (sums.x / S) ** 2, 0.0) * S / max(S - 1, 1)
    worlds = np.maximum(sums.worlds, 1)
    informative = sums.above + sums.below
    signs = scipy.stats.binom.sf(sums.above - 1, informative, 0.5)  # P(at least `above` of them by chance)
    signs = np.where(informative > 0, signs, 1.0)
    # how often agent i's return differs between a copy and its repeat (its noise), over
    # every intervened agent, one added so that a noise never seen is not taken as none
    noisy = (sums.noisy.sum(1, keepdims=True) + 1) / (sums.worlds.sum(1, keepdims=True) + 1)
    counts = scipy.stats.binom.sf(sums.changed - 1, worlds, noisy)  # P(as many changed by noise)
    counts = np.where(sums.changed > 0, counts, 1.0)
    p = np.minimum(1.0, 2 * np.minimum(signs, counts))  # either test, Bonferroni over the two
    np.fill_diagonal(p, 1.0)
    n = sums.g_count
    return_var = sums.g2 / n - (sums.g / n) ** 2 if n else np.zeros(sums.n_agents)
    return Evidence(
        floor=zero_diagonal(sums.floor / worlds),
        p=p,
        p_adjusted=holm(p),
        return_var=np.maximum(return_var, 0.0),
        details={
            "se": zero_diagonal(np.sqrt(var_x / S)),
            "moved": zero_diagonal(sums.above / worlds),
            "unmoved": zero_diagonal(sums.below / worlds),
        },
        test=ROLLOUT_TEST,
        scope=f"{states} sampled states",
    )


ROLLOUT_TEST = (
    "count and sign tests over all worlds: a_j's change of i's return against a repeated copy's "
    "(the env's own noise); Holm over all pairs"
)
GROUP_TEST = (
    "binomial test over the copies that kept a_i and moved i's return by more than a repeated copy's: "
    "how often j was among the agents moved, against the chance q of moving it; Holm over all pairs"
)
PLACEBO_TEST = (
    "one-sided t test of log xi_ij against the level of row i's placebo critics (agent i with an agent "
    "of another episode), their spread pooled over rows; Holm over all pairs"
)


def placebo_evidence(
    xi: np.ndarray,
    rows: np.ndarray,
    placebo: np.ndarray,
    return_var: np.ndarray,
    scope: str,
    measured: np.ndarray | None = None,
) -> Evidence:
    """The critic modes' test (see the module docstring): ``xi [N, N]`` against the placebo
    critics' xi ``placebo [M]``, each of agent ``rows [M]``'s values.  A row's level is the
    mean log xi of its placebos where every row has at least two, else one level is
    pooled over all of them (two agents have one placebo each); ``floor`` is the level.
    ``measured [N, N]`` (default: every pair) are the pairs that had a critic: the others
    are not tested (p 1), and Holm's family is the measured pairs."""
    N = xi.shape[0]
    off = ~np.eye(N, dtype=bool)
    if measured is not None:
        off = off & measured
    tiny = 1e-12 * max(float(xi[off].max(initial=0.0)), float(placebo.max(initial=0.0)), 1e-30)
    log_xi, log_null = np.log(xi + tiny), np.log(placebo + tiny)
    counts = np.bincount(rows, minlength=N)
    M = len(placebo)
    if counts.min() >= 2:  # a level per row: agents' values move on scales of their own
        level = np.bincount(rows, weights=log_null, minlength=N) / counts
        dof, per_row = M - N, counts
    else:
        level, dof, per_row = np.full(N, log_null.mean() if M else 0.0), M - 1, np.full(N, max(M, 1))
    spread = np.sqrt(((log_null - level[rows]) ** 2).sum() / dof) if dof > 0 else 0.0
    if spread > 0:
        z = (log_xi - level[:, None]) / (spread * np.sqrt(1 + 1 / per_row[:, None]))
        p = scipy.stats.t.sf(z, dof)
    else:  # too few placebos, or every placebo alike: nothing to test against
        z, p = np.zeros_like(xi), np.ones_like(xi)
    p = np.where(off, p, 1.0)
    return Evidence(
        floor=zero_diagonal(np.where(~np.eye(N, dtype=bool), np.exp(level)[:, None] - tiny, 0.0)),
        p=p,
        p_adjusted=holm(p, measured),
        return_var=np.maximum(return_var, 0.0),
        details={"z": zero_diagonal(z)},
        test=PLACEBO_TEST,
        scope=scope,
    )


def holm(p: np.ndarray, within: np.ndarray | None = None) -> np.ndarray:
    """Holm's step-down adjusted p-values over the off-diagonal entries (diagonal 1), or
    over those of ``within [N, N]`` alone (the rest 1): the family of tests made."""
    n = p.shape[0]
    family = ~np.eye(n, dtype=bool) if within is None else within & ~np.eye(n, dtype=bool)
    rows, cols = np.nonzero(family)
    values = p[rows, cols]
    order = np.argsort(values, kind="stable")
    m = len(values)
    adjusted = np.minimum(1.0, np.maximum.accumulate((m - np.arange(m)) * values[order]))
    out = np.ones_like(p, dtype=float)
    out[rows[order], cols[order]] = adjusted
    return out


def zero_diagonal(matrix: np.ndarray) -> np.ndarray:
    out = np.array(matrix, dtype=float)
    np.fill_diagonal(out, 0.0)
    return out
