# The locality dividend as the team grows: Loc-FACMAC over the discovered graph's top
# partition against FACMAC (one global critic mixer) and LOMAQ (the same partition, value
# learner) on multi_cartpole at 6, 12, 24 and 48 carts and on bcn at 3 x 3, 4 x 4 and
# 6 x 6 robots.  Every cell gets the same env steps, so each agent has the same
# experience at every N; 3 seeds.  Discovery runs on the simulator (`--mode rollout`):
# the pair critics grow as N^2 and take about 45 minutes at 12 carts, the rollouts under
# 10 s at 48 (BENCHMARKS.md, "Locality at scale").  The mixers read their
# neighbourhood's observations, not the global state, so a cell's cost per agent-step
# stays flat in N; and every cell learns from 64 pieces per update, the recipe's for a
# small team, where the recipe itself takes fewer for a large one: the same experience
# and the same updates at every N.  The soft target rate follows the recipe: 0.05 above
# 12 agents for Loc-FACMAC and FACMAC (0.5 for 12 or fewer), LOMAQ's own 0.01 at every
# N, the rate each learner learns a team of that size at by default.  The report's
# "Locality dividend" section draws the share of the reference against N per algorithm
# and says whether Loc-FACMAC's margin over FACMAC grows with N.
name: scale
envs:
  - {name: multi_cartpole, label: carts-6, args: {n_agents: 6}}
  - {name: multi_cartpole, label: carts-12, args: {n_agents: 12}}
  - {name: multi_cartpole, label: carts-24, args: {n_agents: 24}}
  - {name: multi_cartpole, label: carts-48, args: {n_agents: 48}}
  - {name: bcn, label: bcn-3x3, args: {rows: 3, cols: 3}}
  - {name: bcn, label: bcn-4x4, args: {rows: 4, cols: 4}}
  - {name: bcn, label: bcn-6x6, args: {rows: 6, cols: 6}}
discovery:
  # one agent at a time, as `results/scale` was made (the group design, the default above
  # 12 agents since, finds the same lines; BENCHMARKS.md, "Rollout discovery at 100 agents")
  set: {mode: rollout, rollout_design: one}
partitions:
  top: 1
  fixed: []
algorithms: [locfacmac, facmac, lomaq]
seeds: [0, 1, 2]
steps: 200000
train: {threads: 1, mixer_reads: neighbourhood, batch_size: 64}
evaluation: {episodes: 32}
