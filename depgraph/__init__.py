"""Dependency discovery: pairwise critics, the xi matrix and the dependency graph
(paper Section IV-B, Algorithm 2).

:mod:`depgraph.pair_critics` (all N(N-1) critics q_i^j as one grouped network),
:mod:`depgraph.discover_config` (the settings), :mod:`depgraph.critic_mode` (the training
run that learns xi, with its placebo critics), :mod:`depgraph.rollouts` (xi by
counterfactual rollouts), :mod:`depgraph.significance` (each mode's noise floor and
test), :mod:`depgraph.discovery` (one run of any mode), :mod:`depgraph.graph`
(symmetrisation, thresholds, recovery scores), :mod:`depgraph.exports` (files other
tools read, and :func:`load_graph`) and :mod:`depgraph.report` (what ``locfac discover``
writes).
"""

from depgraph.exports import load_graph

__all__ = ["load_graph"]
