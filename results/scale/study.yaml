name: scale
envs:
- name: multi_cartpole
  args:
    n_agents: 6
  steps: null
  train: {}
  label: carts-6
- name: multi_cartpole
  args:
    n_agents: 12
  steps: null
  train: {}
  label: carts-12
- name: multi_cartpole
  args:
    n_agents: 24
  steps: null
  train: {}
  label: carts-24
- name: multi_cartpole
  args:
    n_agents: 48
  steps: null
  train: {}
  label: carts-48
discovery:
  enabled: true
  steps: null
  num_envs: null
  seed: 0
  set:
    mode: rollout
    rollout_design: one
partitions:
  top: 1
  fixed: []
  methods: null
  max_block_size: null
  graph: discovered
algorithms:
- locfacmac
- facmac
- lomaq
kappas:
- 1
seeds:
- 0
- 1
- 2
steps: 24000
train:
  threads: 1
  mixer_reads: neighbourhood
  batch_size: 64
  log_interval: 3000
settings:
  default: {}
evaluation:
  episodes: 32
  seed: 12345
