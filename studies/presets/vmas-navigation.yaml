# VMAS navigation, 6 agents: each drives to its own goal, and agents that come within a
# collision distance of each other are both penalised, so nearby agents are coupled and
# distant ones are not.  Rewards per agent (the adapter turns shared_rew off).  VMAS keeps
# its copies in tensors, so discovery runs on the simulator (--mode rollout).  Loc-FACMAC
# and LOMAQ over the top 2 discovered partitions and singletons, against FACMAC and QMIX;
# Loc-PPO over the same partitions against MAPPO and IPPO, the on-policy baselines users
# compare against first (they ignore the replay settings: each rollout is learned from once).
# VMAS steps 32 copies for little more than the price of 1, hence num_envs 32.
# results/vmas-navigation holds a reduced run (results/README.md).
name: vmas-navigation
envs:
  - name: vmas/navigation
    label: navigation-6
    args: {n_agents: 6, max_steps: 50}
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
