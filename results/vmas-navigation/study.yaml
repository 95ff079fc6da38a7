name: vmas-navigation
envs:
- name: vmas/navigation
  args:
    n_agents: 6
    max_steps: 50
  steps: null
  train: {}
  label: navigation-6
discovery:
  enabled: true
  steps: null
  num_envs: null
  seed: 0
  set:
    mode: rollout
    rollout_states: 128
    rollout_horizon: 10
partitions:
  top: 1
  fixed:
  - singletons
  methods: null
  max_block_size: null
  graph: discovered
algorithms:
- locfacmac
- lomaq
- facmac
- qmix
- locppo
- mappo
- ippo
kappas:
- 1
seeds:
- 0
- 1
steps: 100000
train:
  threads: 1
  num_envs: 32
settings:
  default: {}
evaluation:
  episodes: 64
  seed: 12345
