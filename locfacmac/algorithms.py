"""The algorithm registry: six algorithms, two learners (ARCHITECTURE.md, "Algorithms").

Every algorithm is a learner (value-based or actor-critic), a mixer kind and, for the
baselines, a fixed partition.  All of them train on the summed local rewards of each
block, so with one block the target is built from the global reward and with singleton
blocks from each agent's own reward.
"""

from __future__ import annotations

from dataclasses import dataclass

from groundwork.configs import lookup


@dataclass(frozen=True)
class Algorithm:
    name: str
    learner: str  # a key of locfacmac.learners.LEARNERS: "value" or "actor_critic"
    mixer: str  # "qmix" (monotonic hypernetwork mixer) or "sum"
    partition: str | None  # a fixed partition SPEC, or None: the user chooses
    kappa: int | None  # a fixed hop radius, or None: the user chooses
    summary: str


ALGORITHMS: dict[str, Algorithm] = {
    a.name: a
    for a in (
        Algorithm("iql", "value", "sum", "singletons", 0, "independent Q-learners on local rewards"),
        Algorithm("vdn", "value", "sum", "single", None, "value decomposition: Q_tot = sum of Q_i"),
        Algorithm("qmix", "value", "qmix", "single", None, "one monotonic mixer on the global reward"),
        Algorithm("lomaq", "value", "qmix", None, None,
                  "one monotonic mixer per block over its kappa-hop neighbourhood, local rewards"),
        Algorithm("facmac", "actor_critic", "qmix", "single", None,
                  "actor-critic with one monotonic critic mixer on the global reward"),
        Algorithm("locfacmac", "actor_critic", "qmix", None, None,
                  "actor-critic with one critic mixer per block over its kappa-hop neighbourhood"),
    )
}  # fmt: skip


def algorithm(name: str) -> Algorithm:
    """The registry entry for ``name``; an unknown name is an error listing the valid ones."""
    return lookup(ALGORITHMS, name, "algorithm")
