# VMAS dispersion, 4 agents and 4 food items: an agent is rewarded for the food it reaches
# first (share_reward off, which the adapter does by itself), so agents compete for items
# rather than collide.  Discovery on the simulator (--mode rollout), the top 2 partitions
# and singletons for Loc-FACMAC and LOMAQ, against FACMAC and QMIX;
# Loc-PPO over the same partitions against MAPPO and IPPO, the on-policy baselines users
# compare against first (they ignore the replay settings: each rollout is learned from once).
# results/vmas-dispersion holds a reduced run (results/README.md).
# VMAS steps 32 copies for little more than the price of 1, hence num_envs 32.
name: vmas-dispersion
envs:
  - name: vmas/dispersion
    label: dispersion-4
    args: {n_agents: 4, max_steps: 50}
discovery:
  set: {mode: rollout, rollout_states: 128, rollout_horizon: 10}
partitions:
  top: 2
  fixed: [singletons]
algorithms: [locfacmac, lomaq, facmac, qmix, locppo, mappo, ippo]
seeds: [0, 1, 2]
steps: 200000
# How to learn is the recipe's (profile=recipe), not set here; only the number of copies
# suits the simulator.
train: {threads: 1, num_envs: 32}
evaluation: {episodes: 64}
