"""Loc-FACMAC: locality-based factorised multi-agent actor-critic, its baselines and
the environments they are trained on.

Subpackages and modules: :mod:`locfacmac.envs` (vectorised environments),
:mod:`locfacmac.algorithms` (the six algorithms as configurations of two learners),
:mod:`locfacmac.learners` (the value and actor-critic learners), :mod:`locfacmac.training`
(``train``: the loop behind ``locfac train``) and :mod:`locfacmac.evaluation`.
"""

__version__ = "0.1.0"
