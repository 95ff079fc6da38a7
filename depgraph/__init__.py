"""Dependency discovery: pairwise critics, the xi matrix and the dependency graph
(paper Section IV-B, Algorithm 2).

:mod:`depgraph.pair_critics` (all N(N-1) critics q_i^j as one grouped network),
:mod:`depgraph.discovery` (the training run that produces xi), :mod:`depgraph.graph`
(symmetrisation, thresholds, recovery scores), :mod:`depgraph.exports` (files other
tools read, and :func:`load_graph`) and :mod:`depgraph.report` (what ``locfac discover``
writes).
"""

from depgraph.exports import load_graph

__all__ = ["load_graph"]
