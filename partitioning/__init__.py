"""Partitions of the agents: the ``Partition`` type and kappa-hop neighbourhoods
(pipeline stage 2).  Pure graph code: it imports no learner and no study.

Proposers, scores and ``locfac partition`` arrive with the partitioning work.
"""

from partitioning.errors import PartitionError
from partitioning.partition import Partition, check_graph_nodes, check_kappa, kappa_hop_neighbourhood

__all__ = ["Partition", "PartitionError", "check_graph_nodes", "check_kappa", "kappa_hop_neighbourhood"]
