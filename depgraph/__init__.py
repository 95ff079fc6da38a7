"""Dependency discovery: pairwise critics, the xi matrix and the dependency graph.

Pipeline stage 1 (paper Section IV-B, Algorithm 2).  Not built yet: it arrives with
the depgraph work (``locfac discover``).  Until then the environments' ``true_graph()``
is the dependency graph every later stage uses.
"""
