"""Partitions of the agents: the ``Partition`` type, proposers, scores and kappa-hop
neighbourhoods (pipeline stage 2).  Not built yet: it arrives with the partitioning
work (``locfac partition``).
"""
