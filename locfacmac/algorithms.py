"""The algorithm registry: nine algorithms, three learners (ARCHITECTURE.md, "Learners").

Every algorithm is a learner (value-based, actor-critic or on-policy), a mixer kind (for
the on-policy learner: what its block values read) and, for the baselines, a fixed
partition.  All of them train on the summed local rewards of each
block, so with one block the target is built from the global reward and with singleton
blocks from each agent's own reward.
"""

from __future__ import annotations

from dataclasses import dataclass

from groundwork.configs import lookup


@dataclass(frozen=True)
class Algorithm:
    name: str
    learner: str  # a key of locfacmac.learners.LEARNERS: "value", "actor_critic" or "on_policy"
    # "qmix" (monotonic hypernetwork mixer) or "sum"; on-policy: "neighbourhood" (each
    # block's value reads the observations of N_kappa(J)) or "state" (the global state)
    mixer: str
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
        Algorithm("ippo", "on_policy", "neighbourhood", "singletons", 0,
                  "PPO, each agent's value on its own observation and local reward"),
        Algorithm("mappo", "on_policy", "state", "single", None,
                  "PPO with one centralised value on the global state and reward"),
        Algorithm("locppo", "on_policy", "neighbourhood", None, None,
                  "PPO with one value per block over its kappa-hop neighbourhood, block rewards"),
    )
}  # fmt: skip


# The algorithm of each learner that takes any partition: what a fixed-partition one's
# user is pointed to for other partitions.
FREE_PARTITION = {"value": "lomaq", "actor_critic": "locfacmac", "on_policy": "locppo"}


def algorithm(name: str) -> Algorithm:
    """The registry entry for ``name``; an unknown name is an error listing the valid ones."""
    return lookup(ALGORITHMS, name, "algorithm")
