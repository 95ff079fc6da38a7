# Continuous bcn, 3 x 3: each robot takes a 2-D velocity command.  Loc-FACMAC over one
# robot per block (kappa 0: each block's critic on its own robot; kappa 1: on its region
# neighbours) against FACMAC, both on the deterministic actor-critic learner, 5 seeds.
# The recipe (the defaults), which has what bcn's tuned profile had, screened on seed 0 at
# 40,000 steps (BENCHMARKS.md, "Continuous actions"): many updates on short pieces of a
# feed-forward actor shared with agent ids, a faster critic, and monotonic critic mixers
# (with signed ones neither learner rose above random play).  Discovery on the simulator
# (--mode rollout, sampled actions) gives the kappa-1 hops.
name: bcn-continuous
envs:
  - name: bcn
    label: bcn-3x3-continuous
    args: {actions: continuous}
discovery:
  set: {mode: rollout}
partitions:
  top: 0
  fixed: [singletons]
algorithms: [locfacmac, facmac]
kappas: [0, 1]
seeds: [0, 1, 2, 3, 4]
steps: 100000
train: {threads: 1, log_interval: 10000}
evaluation: {episodes: 64}
