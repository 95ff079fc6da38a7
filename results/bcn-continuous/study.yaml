name: bcn-continuous
envs:
- name: bcn
  args:
    actions: continuous
  steps: null
  train: {}
  label: bcn-3x3-continuous
discovery:
  enabled: true
  steps: null
  num_envs: null
  seed: 0
  set:
    mode: rollout
partitions:
  top: 0
  fixed:
  - singletons
  methods: null
  max_block_size: null
  graph: discovered
algorithms:
- locfacmac
- facmac
kappas:
- 0
seeds:
- 0
- 1
- 2
- 3
- 4
steps: 100000
train:
  threads: 1
  agent_net: mlp
  share_params: true
  agent_id: true
  chunk_len: 10
  batch_size: 64
  updates_per_iteration: 16
  critic_lr: 0.003
  epsilon_anneal_steps: 30000
  monotonic_mixer: true
  log_interval: 10000
settings:
  default: {}
evaluation:
  episodes: 64
  seed: 12345
