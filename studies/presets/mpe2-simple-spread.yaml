# MPE2 simple_spread through the PettingZoo adapter: 3 agents cover 3 landmarks.  Each
# agent's reward is half its own collision penalty and half the team's coverage term
# (local_ratio 0.5, the env's default), so every agent is coupled to every other through
# the coverage half.  A PettingZoo env cannot be saved and restored, so discovery uses the
# pair critics (the default mode).  Loc-FACMAC and LOMAQ over the top 2 partitions and
# singletons, against FACMAC and QMIX;
# Loc-PPO over the same partitions against MAPPO and IPPO, the on-policy baselines users
# compare against first (they ignore the replay settings: each rollout is learned from once).
# results/mpe2-simple-spread holds a reduced run.
name: mpe2-simple-spread
envs:
  - name: pettingzoo/mpe2.simple_spread_v4
    label: simple-spread-3
    args: {N: 3, local_ratio: 0.5, max_cycles: 25}
discovery:
  steps: 40000
partitions:
  top: 2
  fixed: [singletons]
algorithms: [locfacmac, lomaq, facmac, qmix, locppo, mappo, ippo]
seeds: [0, 1, 2]
steps: 200000
# How to learn is the recipe's (profile=recipe), not set here; only the number of copies
# suits the simulator.
train: {threads: 1, num_envs: 8}
evaluation: {episodes: 64}
