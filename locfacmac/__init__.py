"""Loc-FACMAC: locality-based factorised multi-agent actor-critic, its baselines and
the environments they are trained on.

Subpackages: :mod:`locfacmac.envs` (vectorised environments).  The learners arrive
with the learner work; see the README for the pipeline.
"""

__version__ = "0.1.0"
