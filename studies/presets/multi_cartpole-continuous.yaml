# Continuous multi-cart-pole, 6 carts: each cart's action is a force in [-1, 1] times the
# push.  Discovery on the simulator with sampled actions (--mode rollout), the top 2
# partitions and singletons for Loc-FACMAC against FACMAC, both on the deterministic
# actor-critic learner (the value learners need discrete actions).  results/ holds a
# reduced run (results/README.md).
name: multi_cartpole-continuous
envs:
  - name: multi_cartpole
    label: carts-6-continuous
    args: {n_agents: 6, actions: continuous}
discovery:
  set: {mode: rollout}
partitions:
  top: 2
  fixed: [singletons]
algorithms: [locfacmac, facmac]
seeds: [0, 1, 2]
steps: 500000
train: {threads: 1}
evaluation: {episodes: 64}
